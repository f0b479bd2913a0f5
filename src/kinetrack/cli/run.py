"""``kinetrack run`` and ``kinetrack tracks``: one scenario, simulated or replayed."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import click

from kinetrack.cli.options import (
    COUNT,
    FINITE,
    clean_json,
    fmt,
    friendly_errors,
    given_flags,
    json_option,
    out_file_option,
    replicates_option,
    scenario_from_flags,
    scenario_options,
    seed_option,
)
from kinetrack.config import PARAMETER_UNITS, TRACK_SETTINGS, Scenario


def _payload(scenario: Scenario, summary: dict, **extra: Any) -> dict[str, Any]:
    from kinetrack import __version__
    from kinetrack.engine.simulate import scenario_record

    return {
        **scenario_record(scenario),
        "units": dict(PARAMETER_UNITS),
        **extra,
        **summary,
        "kinetrack_version": __version__,
    }


SHOWN_TARGETS = 4  # per-target rows in the human table; --json has every target


def print_run_table(
    scenario: Scenario, replicates: int, seed: int, summary: dict, regime: str | None
) -> None:
    """The human table of metric means, standard errors and units, and the regime."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"kinetrack run: {replicates} replicates, seed {seed}")
    table.add_column("metric")
    table.add_column("mean", justify="right")
    table.add_column("std. error", justify="right")
    hidden = 0
    for name, values in summary.items():
        target = re.search(r"_target_(\d+)$", name)
        if target is not None and int(target.group(1)) >= SHOWN_TARGETS:
            hidden += 1
            continue
        unit = values["unit"]
        label = f"{name} [{unit}]" if unit != "1" else name
        table.add_row(label, fmt(values["mean"]), fmt(values["se"]))
    console.print(table)
    if hidden:
        console.print(
            f"per-target metrics shown for targets 0-{SHOWN_TARGETS - 1} of "
            f"{scenario.n_targets}; --json gives all {hidden + 2 * SHOWN_TARGETS}"
        )
    coverage = summary["coverage"]["mean"]
    staleness = summary["staleness"]["mean"]
    console.print(
        f"regime coordinates: coverage Lambda = {coverage:.4g}, staleness X = "
        f"{fmt(staleness)} (N={scenario.n_robots}, L={scenario.arena_side:g} m, "
        f"r_c={scenario.comm_radius:g} m, v_t={scenario.target_speed:g} m/s, "
        f"protocol={scenario.protocol})"
    )
    if regime is not None:
        console.print(f"regime: {regime}-limited (see 'kinetrack diagnose')")


def _regime(summary: dict) -> str | None:
    from kinetrack.design.diagnose import regime_of

    staleness = summary["staleness"]["mean"]
    return None if staleness is None else regime_of(summary["coverage"]["mean"], staleness)


@click.command("run")
@scenario_options
@replicates_option
@seed_option
@click.option("--workers", type=COUNT, default=None, help="threads (default: all cores)")
@json_option
@out_file_option(
    "--series", "series_path", "write per-step team AoI, error, informed fraction (CSV)"
)
@friendly_errors()
def run_command(
    replicates: int,
    seed: int,
    workers: int | None,
    as_json: bool,
    series_path: Path | None,
    **options: Any,
) -> None:
    """Simulate one scenario; print metric means with standard errors."""
    from kinetrack.analysis.tables import replicate_summary
    from kinetrack.engine.simulate import simulate
    from kinetrack.outputs import check_output_file, write_csv

    scenario = scenario_from_flags(options)
    if series_path is not None:
        check_output_file(series_path, (".csv",), "series")
    result = simulate(scenario, replicates, seed, workers=workers, series=series_path is not None)
    records, series = result if series_path is not None else (result, None)
    summary = replicate_summary(records)
    if series is not None:
        write_csv(series, series_path)
    if as_json:
        payload = _payload(scenario, summary, replicates=replicates, seed=seed)
        click.echo(json.dumps(clean_json(payload), indent=2))
        return
    print_run_table(scenario, replicates, seed, summary, _regime(summary))
    if series_path is not None:
        click.echo(f"series written to {series_path}")


@click.command("tracks")
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--target-id", default=None, help="CSV/Parquet: the id of the target's rows")
@click.option(
    "--robots",
    "robot_patterns",
    multiple=True,
    help="bag: topics or TF frames of the robots, e.g. '/robot*/odom' (repeatable)",
)
@click.option("--target", "target_pattern", default=None, help="bag: the target's topic or frame")
@click.option("--receive-time", is_flag=True, help="bag: use receive times, not the header stamps")
@click.option(
    "--arena-side",
    type=FINITE,
    default=None,
    help="arena side [m] (default: the bounding box of all samples)",
)
@click.option("--dt", type=FINITE, default=0.1, show_default=True, help="resampling step [s]")
@click.option(
    "--map",
    "map_file",
    type=click.Path(path_type=Path),
    default=None,
    help="replay on this map with line of sight: a ROS map_server YAML, or PNG/PGM/NPY",
)
@click.option(
    "--map-resolution", type=FINITE, default=None, help="cell side [m] of a PNG/PGM/NPY map"
)
@scenario_options(fields=TRACK_SETTINGS, config=False)
@seed_option
@json_option
@friendly_errors(
    {"map_file": "--map", "map_resolution": "--map-resolution", "arena_side": "--arena-side"}
)
def tracks_command(
    path: Path,
    target_id: str | None,
    robot_patterns: tuple[str, ...],
    target_pattern: str | None,
    receive_time: bool,
    arena_side: float | None,
    dt: float,
    map_file: Path | None,
    map_resolution: float | None,
    seed: int,
    as_json: bool,
    **options: Any,
) -> None:
    """Replay logged positions (CSV, Parquet or a ROS bag) through sensing and exchange.

    A CSV or Parquet file has columns t, id, x, y (s, m) and --target-id names the
    target; a bag picks robots with --robots and the target with --target. With --map,
    positions are in the map's frame and links and fixes need a clear line of sight."""
    import pandas as pd

    from kinetrack.analysis.tables import replicate_summary
    from kinetrack.design.tracks import analyze_tracks
    from kinetrack.engine.simulate import scenario_record

    settings = given_flags(options)
    scenario, result, tracks = analyze_tracks(
        path,
        target_id,
        settings,
        dt,
        arena_side,
        seed,
        robots=robot_patterns,
        target=target_pattern,
        receive_time=receive_time,
        map_file=map_file,
        map_resolution=map_resolution,
    )
    records = pd.DataFrame([{**scenario_record(scenario), **result.metrics}])
    summary = replicate_summary(records)
    if as_json:
        payload = _payload(
            scenario,
            summary,
            file=str(path),
            target_id=target_id,
            origin=list(tracks.origin),
            onsets=result.metrics["onsets"],
            regime=_regime(summary),
        )
        click.echo(json.dumps(clean_json(payload), indent=2))
        return
    click.echo(
        f"{path.name}: {scenario.n_robots} robots, {len(tracks.times)} samples every "
        f"{dt:g} s ({scenario.duration:g} s), arena {scenario.arena_side:g} m, mean "
        f"speeds v_r = {tracks.robot_speed:.3g}, v_t = {tracks.target_speed:.3g} m/s"
    )
    if scenario.occupancy is not None:
        click.echo(
            f"map {Path(scenario.map_file).name}: free area {scenario.occupancy.free_area:.4g}"
            " m^2; links and fixes need a clear line of sight"
        )
    click.echo(f"encounter onsets in the window: {result.metrics['onsets']:.0f}")
    print_run_table(scenario, 1, seed, summary, _regime(summary))
