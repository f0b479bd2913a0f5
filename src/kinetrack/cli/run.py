"""``kinetrack run`` and ``kinetrack tracks``: one scenario, simulated or replayed."""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from kinetrack.cli.options import (
    COUNT,
    FINITE,
    READING_GUIDE,
    clean_json,
    fmt,
    friendly_errors,
    given_flags,
    json_option,
    out_file_option,
    readable_seconds,
    replicates_option,
    scenario_from_flags,
    scenario_options,
    seed_option,
)
from kinetrack.config import PARAMETER_UNITS, REPLAY_MAX_GAP, TRACK_SETTINGS, Scenario


def _payload(scenario: Scenario, summary: dict, **extra: Any) -> dict[str, Any]:
    from kinetrack._version import __version__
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
        console.print(READING_GUIDE, soft_wrap=True)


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
    say_if_long(scenario, replicates, workers, series=series_path is not None)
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


LONG_RUN_SECONDS = 60.0
"""Runs estimated to take longer than this [s] say so before they start."""


def say_if_long(
    scenario: Scenario, replicates: int, workers: int | None, series: bool = False
) -> None:
    """One line on stderr before simulations that the cost model expects to be long (a
    crowded arena's pairs in range grow as N^2), so that a user can stop and shrink them.
    A simulation that cannot fit is refused first, in its one line, with no note."""
    import os

    from kinetrack.engine.plan import check_simulation, pairs_in_range, run_seconds

    threads = workers or os.cpu_count() or 1
    check_simulation(scenario, replicates, threads, series)
    seconds = run_seconds(scenario, replicates, threads)
    if seconds > LONG_RUN_SECONDS:
        took = readable_seconds(seconds)
        click.echo(
            f"note: this may take about {took}: {replicates} x {scenario.n_steps} steps of "
            f"{scenario.n_robots} robots, about {pairs_in_range(scenario):.3g} pairs within "
            "radio range a step (Ctrl-C stops it)",
            err=True,
        )


REPLAY_DEFAULTS = {
    "robot_speed": "the robots' mean speed measured in the data",
    "target_speed": "the target's mean speed measured in the data",
    "tau_fresh": "r_s / v_t, with v_t measured in the data",
}
"""Help text of the replay's defaults that come from the data."""
SHOWN_PRESENCE = 20  # robots listed one per line; --json lists all


def replay_options(grid: bool = True) -> Callable:
    """The options that read a log (``tracks`` and ``animate --tracks``); ``animate``
    has its own ``--dt``, ``--arena-side`` and ``--map-resolution`` (``grid=False``)."""
    options = [
        click.option("--target-id", default=None, help="CSV/Parquet: the id of the target's rows"),
        click.option(
            "--robots",
            "robot_patterns",
            multiple=True,
            help="bag: topics or TF frames of the robots, e.g. '/robot*/odom' (repeatable)",
        ),
        click.option(
            "--target", "target_pattern", default=None, help="bag: the target's topic or frame"
        ),
        click.option(
            "--receive-time", is_flag=True, help="bag: use receive times, not the header stamps"
        ),
        click.option(
            "--max-gap",
            type=FINITE,
            default=REPLAY_MAX_GAP,
            show_default=True,
            help="longest pause [s] between a robot's samples that still counts as present",
        ),
        click.option(
            "--map",
            "log_map",  # not map_file: that is animate's --map-file, a simulation's map
            type=click.Path(path_type=Path),
            default=None,
            help="replay on this map with line of sight: a ROS map_server YAML, or PNG/PGM/NPY",
        ),
    ]
    if grid:
        options += [
            click.option(
                "--arena-side",
                type=FINITE,
                default=None,
                help="arena side [m] (default: the bounding box of all samples)",
            ),
            click.option(
                "--dt", type=FINITE, default=0.1, show_default=True, help="replay step [s]"
            ),
            click.option(
                "--map-resolution",
                type=FINITE,
                default=None,
                help="cell side [m] of a PNG/PGM/NPY map",
            ),
        ]

    def wrap(func: Callable) -> Callable:
        for option in reversed(options):
            func = option(func)
        return func

    return wrap


LOG_OPTIONS = ("arena_side", "dt", "map_resolution", "max_gap", "receive_time")


def log_reading(options: dict[str, Any], grid: bool = True) -> tuple[str | None, dict[str, Any]]:
    """Pop :func:`replay_options`' values (``grid`` as there): the target id, and the
    keywords of :func:`~kinetrack.replay.tracks.analyze_tracks` that say how to read the
    log."""
    target_id = options.pop("target_id")
    names = LOG_OPTIONS if grid else ("max_gap", "receive_time")
    reading = {name: options.pop(name) for name in names}
    reading["map_file"] = options.pop("log_map")
    reading["robots"] = options.pop("robot_patterns")
    reading["target"] = options.pop("target_pattern")
    return target_id, reading


def replay_payload(
    path: Path, scenario: Scenario, result: Any, tracks: Any, target_id: str | None
) -> dict[str, Any]:
    """What ``tracks --json`` says: only what applies to a replay."""
    from kinetrack._version import __version__
    from kinetrack.metric_names import METRIC_UNITS
    from kinetrack.replay.tracks import scale_note

    metrics = result.metrics
    units = {**METRIC_UNITS, "present_fraction": "1"}
    settings = {name: getattr(scenario, name) for name in TRACK_SETTINGS}
    settings["tau_fresh"] = scenario.fresh_threshold
    grid = scenario.occupancy
    return {
        "replay": str(path),
        "target_id": target_id,
        "n_robots": scenario.n_robots,
        "duration": scenario.duration,
        "dt": scenario.dt,
        "max_gap": tracks.max_gap,
        "arena_side": scenario.arena_side,
        "origin": list(tracks.origin),
        "map": None
        if grid is None
        else {
            "file": scenario.map_file,
            "resolution": grid.resolution,
            "free_area": grid.free_area,
            "line_of_sight": scenario.line_of_sight,
        },
        "measured_speeds": {"robot_speed": tracks.robot_speed, "target_speed": tracks.target_speed},
        "settings": settings,
        "units": {**{name: PARAMETER_UNITS.get(name, "1") for name in settings}, **units},
        "presence": [dataclasses.asdict(note) for note in tracks.presence],
        "target_pauses": [list(pause) for pause in tracks.target_pauses],
        "scale_note": scale_note(scenario),
        "z_spread": tracks.z_spread,
        "metrics": {
            name: {"value": metrics[name], "unit": units[name]} for name in units if name in metrics
        },
        "regime": _regime_of(metrics),
        "kinetrack_version": __version__,
    }


def _regime_of(metrics: dict[str, float]) -> str | None:
    from kinetrack.design.diagnose import regime_of

    staleness = metrics["staleness"]
    if not (staleness > 0 and metrics["coverage"] > 0):
        return None
    return regime_of(metrics["coverage"], staleness)


def print_replay(path: Path, scenario: Scenario, result: Any, tracks: Any, given: dict) -> None:
    """The human account of a replay: what was replayed, who came and went, the metrics."""
    from rich.console import Console
    from rich.table import Table

    from kinetrack.metric_names import METRIC_UNITS
    from kinetrack.replay.outputs import replay_title
    from kinetrack.replay.tracks import scale_note

    console = Console()
    box = "given" if "arena_side" in given else "the samples' bounding box"
    speeds = []
    for name, symbol in (("robot_speed", "v_r"), ("target_speed", "v_t")):
        measured = getattr(tracks, name)
        if name in given:
            speeds.append(
                f"{symbol} = {getattr(scenario, name):.3g} m/s (given; measured {measured:.3g})"
            )
        else:
            speeds.append(f"{symbol} = {measured:.3g} m/s (measured)")
    click.echo(replay_title(path.name, scenario))
    click.echo(f"arena {scenario.arena_side:g} m ({box}); speeds {', '.join(speeds)}")
    if scenario.occupancy is not None:
        click.echo(
            f"map {Path(scenario.map_file).name}: free area {scenario.occupancy.free_area:.4g}"
            " m^2; links and fixes need a clear line of sight"
        )
    target_note = tracks.target_note()
    if target_note is not None:
        click.echo(target_note)
    for note in (scale_note(scenario), tracks.height_note()):
        if note is not None:
            click.echo(note)
    for note in tracks.presence[:SHOWN_PRESENCE]:
        click.echo(note.describe(scenario.duration))
    hidden = len(tracks.presence) - SHOWN_PRESENCE
    if hidden > 0:
        click.echo(
            f"... and {hidden} more robots present for less than the whole replay "
            "(--json lists every one)"
        )
    metrics = result.metrics
    click.echo(f"encounter onsets in the window: {metrics['onsets']:.0f}")
    table = Table(title="metrics of the replay")
    table.add_column("metric")
    table.add_column("value", justify="right")
    units = {**METRIC_UNITS, "present_fraction": "1"}
    for name, unit in units.items():
        if name in metrics and name != "onsets":
            table.add_row(f"{name} [{unit}]" if unit != "1" else name, fmt(metrics[name]))
    console.print(table)
    console.print(
        f"regime coordinates: coverage Lambda = {metrics['coverage']:.4g}, staleness X = "
        f"{fmt(metrics['staleness'])} (N={scenario.n_robots}, L={scenario.arena_side:g} m, "
        f"r_c={scenario.comm_radius:g} m, v_t={scenario.target_speed:.3g} m/s, "
        f"protocol={scenario.protocol})"
    )
    regime = _regime_of(metrics)
    if regime is not None:
        console.print(f"regime: {regime}-limited (see 'kinetrack diagnose')")
        console.print(READING_GUIDE, soft_wrap=True)


@click.command("tracks")
@click.argument("path", type=click.Path(path_type=Path))
@replay_options()
@scenario_options(fields=TRACK_SETTINGS, config=False, defaults=REPLAY_DEFAULTS)
@seed_option
@json_option
@out_file_option(
    "--series", "series_path", "write per-step team AoI, error, informed and present shares (CSV)"
)
@out_file_option(
    "--plot", "plot_path", "draw the series and the regime-map point (PNG, PDF or SVG)"
)
@friendly_errors(
    {"map_file": "--map", "map_resolution": "--map-resolution", "arena_side": "--arena-side",
     "max_gap": "--max-gap"}
)  # fmt: skip
def tracks_command(
    path: Path,
    seed: int,
    as_json: bool,
    series_path: Path | None,
    plot_path: Path | None,
    **options: Any,
) -> None:
    """Replay logged positions (CSV, Parquet or a ROS bag) through sensing and exchange.

    A CSV or Parquet file has columns t, id, x, y (s, m) and --target-id names the
    target; a bag picks robots with --robots and the target with --target. The replay
    spans the target's samples; a robot takes part only while it is logged (a pause
    longer than --max-gap is an absence). With --map, positions are in the map's frame
    and links and fixes need a clear line of sight."""
    from kinetrack.replay.outputs import replay_log

    target_id, log_options = log_reading(options)
    settings = given_flags(options)
    scenario, result, tracks = replay_log(
        path,
        target_id,
        settings,
        seed=seed,
        series_path=series_path,
        plot_path=plot_path,
        **log_options,
    )
    if as_json:
        payload = replay_payload(path, scenario, result, tracks, target_id)
        click.echo(json.dumps(clean_json(payload), indent=2))
        return
    given = {**settings, **({"arena_side": 1} if log_options["arena_side"] is not None else {})}
    print_replay(path, scenario, result, tracks, given)
    if series_path is not None:
        click.echo(f"series written to {series_path}")
    if plot_path is not None:
        click.echo(f"figure written to {plot_path}")
