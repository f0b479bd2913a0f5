"""Design tools: ``diagnose``, ``design``, ``animate`` and ``surrogate``."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Any

import click

from kinetrack.cli.options import (
    COUNT,
    FINITE,
    READING_GUIDE,
    as_flags,
    clean_json,
    friendly_errors,
    given_flags,
    json_option,
    out_file_option,
    processes_option,
    replicates_option,
    scenario_from_flags,
    scenario_options,
    seed_option,
)
from kinetrack.cli.run import log_reading, replay_options, say_if_long
from kinetrack.config import DESIGN_MAX_RUNS, DESIGN_PARAMETERS, ConfigError


@click.command("diagnose")
@scenario_options
@click.option("--aoi", type=FINITE, default=None, help="a measured AoI [s]")
@click.option(
    "--simulate",
    "do_simulate",
    is_flag=True,
    help="measure AoI and error by simulation and confirm every intervention",
)
@replicates_option
@seed_option
@json_option
@out_file_option("--plot", "plot_path", "mark the design on the regime map (PNG)")
@friendly_errors({"aoi": "--aoi"})
def diagnose_command(
    aoi: float | None,
    do_simulate: bool,
    replicates: int,
    seed: int,
    as_json: bool,
    plot_path: Path | None,
    **options: Any,
) -> None:
    """Place a design on the (Lambda, X) map; name its limit; rank interventions."""
    from kinetrack.design.diagnose import diagnose, plot_design
    from kinetrack.outputs import check_output_file

    scenario = scenario_from_flags(options)
    if plot_path is not None:
        check_output_file(plot_path, (".png",), "plot")
    if do_simulate:  # the design, then each intervention that applies, on common seeds
        from kinetrack.design.diagnose import INTERVENTIONS, applicable

        designs = 1 + sum(applicable(scenario, name) for name in INTERVENTIONS)
        say_if_long(scenario, designs * replicates, None)
    result = diagnose(scenario, aoi=aoi, simulate=do_simulate, replicates=replicates, seed=seed)
    if plot_path is not None:
        plot_design(result, plot_path, scenario)
    if as_json:
        click.echo(json.dumps(clean_json(result.to_dict()), indent=2))
        return
    click.echo(f"coverage Lambda = {result.coverage:.4g}")
    click.echo(f"AoI = {result.aoi:.4g} s ({result.aoi_source}; Gamma = {result.gamma:.3g})")
    click.echo(f"staleness X = {result.staleness:.4g}")
    click.echo(
        f"predicted error = {result.error:.3f} d_max (10-90% interval {result.error_low:.3f}"
        f" to {result.error_high:.3f}, surrogate)"
    )
    if result.error_source != "surrogate":
        click.echo(f"note: {as_flags(result.error_source)}")
    if result.outside_data:
        click.echo(f"note: {as_flags(result.outside_data)}")
    if result.unseen:
        click.echo(f"note: {as_flags(result.unseen)}")
    if result.simulated_error is not None:
        click.echo(
            f"simulated error = {result.simulated_error:.4f} +- "
            f"{result.simulated_error_se:.4f} d_max ({replicates} replicates)"
        )
    click.echo(f"binding limit: {result.limit}: {result.reason}")
    ranked_by = "simulated" if do_simulate else "predicted"
    for heading, wanted in (
        (f"interventions for the {result.limit} limit", True),
        ("other interventions", False),
    ):
        items = [i for i in result.interventions if (result.limit in i.addresses) == wanted]
        if not items:
            continue
        click.echo(f"{heading}, by {ranked_by} gain:")
        for item in items:
            line = (
                f"  {item.name:<30} predicted error {item.predicted_error:.3f} "
                f"(gain {item.predicted_gain:+.3f})"
            )
            if item.simulated_gain is not None:
                low, high = item.simulated_gain_interval
                line += (
                    f"; simulated {item.simulated_error:.3f} (gain {item.simulated_gain:+.3f},"
                    f" 90% interval {low:+.3f} to {high:+.3f}"
                    f"{', within noise' if item.within_noise else ''})"
                )
            if item.note:
                line += f"  note: {item.note}"
            click.echo(line)
    if plot_path is not None:
        click.echo(f"regime map written to {plot_path}")
    click.echo(READING_GUIDE)


def _over_values(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ConfigError(
            f"over values must be numbers separated by commas (got {text!r})"
        ) from None
    if not values or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"over values must be finite numbers separated by commas (got {text!r})")
    return values


@click.command("design")
@scenario_options
@click.option("--target-error", type=FINITE, required=True, help="error to reach [d_max]")
@click.option(
    "--vary",
    type=click.Choice(DESIGN_PARAMETERS),
    required=True,
    help="the field to size (for a team of groups, that of the last group)",
)
@click.option(
    "--quantile",
    type=FINITE,
    default=None,
    help="size so that this share of runs (deployments) meets the target, not the mean",
)
@click.option(
    "--over",
    nargs=2,
    type=(str, str),
    default=None,
    metavar="FIELD VALUES",
    help="a frontier: the answer for each of these values of another field, e.g. "
    "--over comm_radius 5,10,15,20",
)
@click.option(
    "--max-runs",
    type=COUNT,
    default=DESIGN_MAX_RUNS,
    show_default=True,
    help="runs one design's search may spend; the answer found is then run as often as "
    "the most-run value tried, which may add a few more (the output counts them all)",
)
@click.option(
    "--spares",
    is_flag=True,
    help="with --failure-rate: also size the team without failures, and say how many "
    "spare robots the failures cost",
)
@replicates_option
@seed_option
@json_option
@out_file_option("--plot", "plot_path", "draw the answer (or the frontier): PNG, PDF or SVG")
@friendly_errors(
    {
        "quantile": "--quantile",
        "over": "--over",
        "max_runs": "--max-runs",
        "spares": "--spares",
        "target_error": "--target-error",
    }
)
def design_command(
    target_error: float,
    vary: str,
    quantile: float | None,
    over: tuple[str, str] | None,
    max_runs: int,
    spares: bool,
    replicates: int,
    seed: int,
    as_json: bool,
    plot_path: Path | None,
    **options: Any,
) -> None:
    """Smallest (largest for arena_side) value of --vary reaching --target-error, with a
    90% interval; with --over, the frontier of such answers over a second field."""
    from kinetrack.design.inverse import run_design

    scenario = scenario_from_flags(options)
    over_field, over_values = (over[0], _over_values(over[1])) if over else (None, None)
    with _progress(not as_json) as tell:
        outcome = run_design(
            scenario, target_error, vary, over=over_field, over_values=over_values,
            plot_path=plot_path, progress=tell, replicates=replicates, seed=seed,
            quantile=quantile, max_runs=max_runs, spares=spares,
        )  # fmt: skip
    if as_json:
        click.echo(json.dumps(clean_json(outcome.to_dict()), indent=2))
        return
    for result_line in outcome.lines():
        click.echo(as_flags(result_line))
    if plot_path is not None:
        click.echo(f"figure written to {plot_path}")


@contextlib.contextmanager
def _progress(show: bool):
    """A status line on the terminal (stderr) while a design runs."""
    from rich.console import Console

    console = Console(stderr=True)
    if not show or not console.is_terminal:
        yield None
        return
    with console.status("design: starting") as status:
        yield lambda runs, text: status.update(f"design: {runs} runs; {text}")


ANIMATE_FLAGS = {
    "out": "--out",
    "max_gap": "--max-gap",
    "tracks_path": "--tracks",
    "every": "--every",
    "log_map": "--map",  # the replay's map; `map_file` is named by the branch (below)
}


@click.command("animate")
@scenario_options
@out_file_option(
    "--out", "out", "run.gif or run.mp4; run.png writes the last frame as a still", required=True
)
@seed_option
@click.option("--every", type=COUNT, default=None, help="steps per frame (default ~120 frames)")
@click.option("--fps", type=COUNT, default=20, show_default=True, help="frames per second")
@click.option(
    "--tracks",
    "tracks_path",
    type=click.Path(path_type=Path),
    default=None,
    help="animate the replay of this log (CSV, Parquet or a ROS bag) instead of a simulation",
)
@replay_options(grid=False)
@friendly_errors(ANIMATE_FLAGS)
def animate_command(
    out: Path, seed: int, every: int | None, fps: int, tracks_path: Path | None, **options: Any
) -> None:
    """Animate one run: robots coloured by AoI, target, disks, links, live AoI.

    With --tracks LOG, animate the replay of a log as 'kinetrack tracks' replays it (its
    options, and --dt, --arena-side and --map-resolution); absent robots are hidden."""
    from kinetrack.animation.replay import animate_log

    target_id, reading = log_reading(options, grid=False)
    reading["log_map"] = reading.pop("map_file")
    settings = given_flags(options)
    config = options.pop("config", None)
    if tracks_path is not None and "map_file" in settings:
        raise ConfigError("--map-file is a simulation's map: the map of a log is --map")
    # `map_file` is the replay's --map, or a simulation's --map-file
    flags = {**ANIMATE_FLAGS, "map_file": "--map" if tracks_path else "--map-file"}
    path = friendly_errors(flags)(animate_log)(
        out, seed=seed, every=every, fps=fps, tracks_path=tracks_path, target_id=target_id,
        settings=settings, config=config, **reading,
    )  # fmt: skip
    what = "still (the last frame)" if path.suffix.lower() == ".png" else "animation"
    click.echo(f"{what} written to {path}")


@click.command("surrogate")
@out_file_option(
    "--out",
    "out",
    "surrogate JSON to write (the shipped one is kinetrack/data/surrogate.json)",
    required=True,
)
@click.option(
    "--store",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="study stores, reused when present (default: beside --out, named after it: "
    "surrogate.json -> surrogate-store)",
)
@processes_option
@click.option("--replicates", type=COUNT, default=None, help="override the factorial's 10")
@friendly_errors({"out": "--out", "directory": "--store"})
def surrogate_command(
    out: Path, store: Path | None, workers: int | None, replicates: int | None
) -> None:
    """Rebuild the design surrogate from the factorial studies (crw, lawnmower, CV)."""
    from kinetrack.pipelines import build_surrogate

    store = store if store is not None else out.with_name(f"{out.stem}-store")
    payload = build_surrogate(out, store, workers=workers, replicates=replicates)
    gamma = payload["gamma"]
    click.echo(
        f"surrogate written to {out} (its studies in {store}): Gamma fit R^2 (log) crw "
        f"{gamma['crw']['r2_log_gamma']:.3f}, lawnmower "
        f"{gamma['lawnmower']['r2_log_gamma']:.3f}; error model CV RMSE "
        f"{payload['error']['crw']['cv_rmse']:.3f}"
    )
