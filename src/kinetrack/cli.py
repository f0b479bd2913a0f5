"""The ``kinetrack`` command line.

Bad input anywhere gives one line ``error: ...`` on stderr and exit status 2, no traceback.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from kinetrack.config import (
    FIELD_NAMES,
    ConfigError,
    Scenario,
    load_scenario,
    make_scenario,
    require_count,
)

FLAG_TYPES = {int: int, float: float}


# Options shared by several commands.
seed_option = click.option(
    "--seed", type=int, default=2026, show_default=True, help="study seed (MODEL.md section 5)"
)
json_option = click.option("--json", "as_json", is_flag=True, help="print one JSON object")
quiet_option = click.option("--quiet", is_flag=True, help="no progress output")
replicates_option = click.option(
    "--replicates", type=int, default=10, show_default=True, help="independent runs"
)
override_replicates_option = click.option(
    "--replicates", type=int, default=None, help="override the study's replicate count"
)
processes_option = click.option(
    "--workers", type=int, default=None, help="worker processes (default: all cores)"
)
executor_options = (
    click.option(
        "--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True
    ),
    click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT"),
)


analysis_options = (
    click.option(
        "--band-quantiles",
        nargs=2,
        type=float,
        default=(0.25, 0.75),
        show_default=True,
        help="completion fractions bounding the access band",
    ),
    click.option(
        "--raw-coverage",
        is_flag=True,
        help="enter Lambda raw, not as log10 Lambda, in the predictive models",
    ),
    click.option(
        "--connected-threshold",
        type=float,
        default=0.60,
        show_default=True,
        help="Lambda above which runs form the connected subset (Table 3)",
    ),
)


def analysis_settings(band_quantiles, raw_coverage: bool, connected_threshold: float):
    """AnalysisOptions from the analysis flags."""
    from kinetrack.report import AnalysisOptions

    return AnalysisOptions(
        band_quantiles=tuple(band_quantiles),
        log_coverage=not raw_coverage,
        coverage_threshold=connected_threshold,
    )


def out_dir_option(help_text: str) -> Callable:
    return click.option(
        "--out",
        "out",
        type=click.Path(file_okay=False, path_type=Path),
        required=True,
        help=help_text,
    )


def apply(*decorators: Callable) -> Callable:
    """Apply several option decorators at once (in the order listed)."""

    def wrap(func: Callable) -> Callable:
        for decorator in reversed(decorators):
            func = decorator(func)
        return func

    return wrap


def friendly_errors(func: Callable) -> Callable:
    """Turn a :class:`ConfigError` into one line on stderr and exit status 2."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except ConfigError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)

    return wrapper


def scenario_options(
    func: Callable | None = None, *, fields: tuple[str, ...] = FIELD_NAMES, config: bool = True
) -> Callable:
    """Add ``--config FILE`` and one flag per scenario field (``--n-robots`` ...).

    Flags take text and are validated by the Scenario model, so every bad value gets the
    same message form as a bad file entry.
    """
    if func is None:
        return functools.partial(scenario_options, fields=fields, config=config)
    for name in reversed(fields):
        info = Scenario.model_fields[name]
        default = info.default
        func = click.option(
            f"--{name.replace('_', '-')}",
            name,
            type=str,
            default=None,
            help=f"{info.description} (default {default})",
        )(func)
    if not config:
        return func
    return click.option(
        "--config",
        "config",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="scenario file (TOML, YAML or JSON); flags override it",
    )(func)


def given_flags(options: dict[str, Any]) -> dict[str, Any]:
    """Pop the scenario field flags that were given on the command line."""
    given = {name: options.pop(name) for name in FIELD_NAMES if name in options}
    given = {k: v for k, v in given.items() if v is not None}
    if given.get("tau_fresh", "").lower() in ("none", "default"):
        given["tau_fresh"] = None
    return given


def scenario_from_flags(options: dict[str, Any]) -> Scenario:
    """Build the scenario from ``--config`` and the field flags that were given."""
    given = given_flags(options)
    config = options.pop("config", None)
    if config is not None:
        return load_scenario(config, **given)
    return make_scenario(given)


def _finite_or_none(value: float) -> float | None:
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


def metric_summary(records) -> dict[str, dict[str, float | None]]:
    """Per-metric mean and standard error over replicates (SE is None for one run)."""
    from kinetrack.metrics import METRIC_NAMES

    out = {}
    for name in METRIC_NAMES:
        column = records[name].astype(float)
        count = int(column.notna().sum())
        mean = float(column.mean()) if count else math.nan
        se = float(column.std(ddof=1) / math.sqrt(count)) if count > 1 else math.nan
        out[name] = {"mean": _finite_or_none(mean), "se": _finite_or_none(se)}
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="kinetrack")
def cli() -> None:
    """kinetrack: encounter-based information propagation in multi-robot tracking."""


@cli.command("run")
@scenario_options
@replicates_option
@seed_option
@click.option("--workers", type=int, default=None, help="threads (default: all cores)")
@json_option
@click.option(
    "--series",
    "series_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="write per-step team AoI, error, informed fraction (CSV)",
)
@friendly_errors
def run_command(
    replicates: int,
    seed: int,
    workers: int | None,
    as_json: bool,
    series_path: Path | None,
    **options: Any,
) -> None:
    """Simulate one scenario and print metric means with standard errors."""
    from kinetrack import __version__
    from kinetrack.engine.simulate import scenario_record, simulate

    scenario = scenario_from_flags(options)
    require_count("replicates", replicates)
    require_count("workers", workers)
    if series_path is not None and series_path.suffix.lower() != ".csv":
        raise ConfigError(f"series must be a .csv file (got {str(series_path)!r})")
    result = simulate(scenario, replicates, seed, workers=workers, series=series_path is not None)
    records, series = result if series_path is not None else (result, None)
    summary = metric_summary(records)
    if series is not None:
        series_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = series_path.with_name(series_path.name + ".part")
        series.to_csv(tmp, index=False)
        tmp.replace(series_path)
    if as_json:
        payload = {
            **scenario_record(scenario),
            "replicates": replicates,
            "seed": seed,
            **summary,
            "kinetrack_version": __version__,
        }
        click.echo(json.dumps(payload, indent=2))
        return
    _print_run_table(scenario, replicates, seed, summary, series_path)


def _print_run_table(
    scenario: Scenario, replicates: int, seed: int, summary: dict, series_path: Path | None
) -> None:
    from rich.console import Console
    from rich.table import Table

    from kinetrack.metrics import METRIC_NAMES

    console = Console()
    table = Table(title=f"kinetrack run: {replicates} replicates, seed {seed}")
    table.add_column("metric")
    table.add_column("mean", justify="right")
    table.add_column("std. error", justify="right")
    units = {
        "aoi": "s",
        "aoi_informed": "s",
        "neighbors": "robots",
        "encounter_rate": "1/s",
        "pair_encounter_rate": "1/s",
        "error": "d_max",
        "error_informed": "d_max",
    }
    for name in METRIC_NAMES:
        mean, se = summary[name]["mean"], summary[name]["se"]
        label = f"{name} [{units[name]}]" if name in units else name
        table.add_row(label, _fmt(mean), _fmt(se))
    console.print(table)
    lam = summary["coverage"]["mean"]
    x = summary["staleness"]["mean"]
    console.print(
        f"regime coordinates: coverage Lambda = {lam:.4g}, staleness X = {_fmt(x)} "
        f"(N={scenario.n_robots}, L={scenario.arena_side:g} m, r_c={scenario.comm_radius:g} m, "
        f"v_t={scenario.target_speed:g} m/s, protocol={scenario.protocol})"
    )
    if x is not None:
        console.print(f"regime: {regime_of(lam, x)}-limited (see 'kinetrack diagnose')")
    if series_path is not None:
        console.print(f"series written to {series_path}")


@cli.group("study")
def study_group() -> None:
    """List, inspect and run studies (the paper's, or your own study files)."""


@study_group.command("list")
@friendly_errors
def study_list() -> None:
    """The bundled studies with their sizes."""
    from kinetrack.studies.catalog import list_studies

    for study in list_studies():
        conditions = len(study.condition_overrides())
        click.echo(
            f"{study.name:<20} {conditions:>4} conditions x {len(study.protocols)} "
            f"protocols x {study.replicates} replicates = {study.n_runs:>5} runs   "
            f"{study.description}"
        )


@study_group.command("show")
@click.argument("study")
@override_replicates_option
@click.option("--workers", type=int, default=None, help="cores for the time estimate")
@friendly_errors
def study_show(study: str, replicates: int | None, workers: int | None) -> None:
    """Conditions, runs and estimated time of STUDY (a bundled name or a file)."""
    from kinetrack.studies.executors import default_workers
    from kinetrack.studies.runner import estimate_seconds, resolve_study

    spec = resolve_study(study, replicates)
    cores = workers or default_workers()
    conditions = spec.expand()
    click.echo(f"study {spec.name}: {spec.description}")
    click.echo(
        f"seed {spec.seed}, protocols {', '.join(spec.protocols)}, {spec.replicates} replicates"
    )
    click.echo(
        f"{len(conditions)} conditions, {spec.n_runs} runs; estimated "
        f"{estimate_seconds(spec, cores):.0f} s on {cores} cores"
    )
    varied = sorted({k for _, fields in spec.condition_overrides() for k in fields})
    click.echo(f"{'#':>4} {'group':<22}" + "".join(f" {k:>13}" for k in varied) + f" {'Lambda':>8}")
    for cond in conditions:
        values = "".join(f" {getattr(cond.scenario, k)!s:>13}" for k in varied)
        click.echo(f"{cond.index:>4} {cond.group:<22}{values} {cond.scenario.coverage:>8.3f}")


@study_group.command("run")
@click.argument("study")
@out_dir_option("store directory (re-run the same command to resume)")
@processes_option
@apply(*executor_options)
@override_replicates_option
@quiet_option
@friendly_errors
def study_run(
    study: str,
    out: Path,
    workers: int | None,
    executor: str,
    scheduler: str | None,
    replicates: int | None,
    quiet: bool,
) -> None:
    """Run STUDY (a bundled name or a file) into the store --out, resuming if present."""
    from kinetrack.studies.runner import resolve_study, run_study

    spec = resolve_study(study, replicates)
    start = time.monotonic()
    table = run_study(spec, out, executor, workers=workers, scheduler=scheduler, progress=not quiet)
    click.echo(
        f"{spec.name}: {len(table)} runs in {out} ({time.monotonic() - start:.1f} s this session)"
    )


@cli.command("analyze")
@click.argument("dirs", nargs=-1, required=True, type=click.Path(file_okay=False, path_type=Path))
@out_dir_option("report directory")
@apply(*analysis_options)
@friendly_errors
def analyze_command(dirs: tuple[Path, ...], out: Path, **settings: Any) -> None:
    """Analyse study stores DIR... and write figures, tables and the report to --out."""
    from kinetrack.report import build_report
    from kinetrack.studies.store import ResultStore, load_results

    start = time.monotonic()
    tables = {}
    for directory in dirs:
        name = (
            ResultStore(directory).saved_study().name
            if (directory / "study.json").exists()
            else None
        )
        if name is None:
            raise ConfigError(f"{str(directory)!r} holds no kinetrack study (no study.json)")
        table = load_results(directory)
        if table.empty:
            raise ConfigError(f"{str(directory)!r} holds no finished runs yet")
        tables[name] = table
    report = build_report(tables, out, started=start, options=analysis_settings(**settings))
    _print_report_summary(report)


@cli.command("reproduce")
@out_dir_option("report directory (its store/ is reused on a re-run)")
@click.option("--quick", is_flag=True, help="2 replicates, 100 s runs, coarser sweeps")
@processes_option
@apply(*executor_options)
@quiet_option
@apply(*analysis_options)
@friendly_errors
def reproduce_command(
    out: Path,
    quick: bool,
    workers: int | None,
    executor: str,
    scheduler: str | None,
    quiet: bool,
    **settings: Any,
) -> None:
    """Run every study the paper needs, every analysis, and write report.html/report.md."""
    from kinetrack.report import reproduce

    report = reproduce(
        out,
        quick=quick,
        workers=workers,
        executor=executor,
        scheduler=scheduler,
        progress=not quiet,
        options=analysis_settings(**settings),
    )
    _print_report_summary(report)


def _print_report_summary(report) -> None:
    click.echo(
        f"report: {report.out / 'report.html'} and {report.out / 'report.md'} "
        f"({len(report.files)} files)"
    )
    if report.differences:
        click.echo(f"{len(report.differences)} numbers differ from the paper's (both shown):")
        for line in report.differences:
            click.echo(f"  - {line}")
    else:
        click.echo("every compared number agrees with the paper within tolerance")


def regime_of(coverage: float, staleness: float) -> str:
    """The binding limit at (Lambda, X) on the shipped surrogate's access band."""
    from kinetrack.diagnose import binding_limit
    from kinetrack.surrogate import Surrogate

    return binding_limit(coverage, staleness, Surrogate.load().access_band["interval_high"])


@cli.command("diagnose")
@scenario_options
@click.option("--aoi", type=float, default=None, help="a measured AoI [s]")
@click.option(
    "--simulate",
    "do_simulate",
    is_flag=True,
    help="measure AoI and error by simulation and confirm every intervention",
)
@replicates_option
@seed_option
@json_option
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="mark the design on the regime map (PNG)",
)
@friendly_errors
def diagnose_command(
    aoi: float | None,
    do_simulate: bool,
    replicates: int,
    seed: int,
    as_json: bool,
    plot_path: Path | None,
    **options: Any,
) -> None:
    """Place a design on the (Lambda, X) map, name its binding limit, rank interventions."""
    from kinetrack.diagnose import diagnose

    scenario = scenario_from_flags(options)
    require_count("replicates", replicates)
    if plot_path is not None and plot_path.suffix.lower() != ".png":
        raise ConfigError(f"plot must be a .png file (got {str(plot_path)!r})")
    result = diagnose(scenario, aoi=aoi, simulate=do_simulate, replicates=replicates, seed=seed)
    if plot_path is not None:
        _plot_design(result, plot_path)
    if as_json:
        click.echo(json.dumps(_clean(result.to_dict()), indent=2))
        return
    click.echo(f"coverage Lambda = {result.coverage:.4g}")
    click.echo(f"AoI = {result.aoi:.4g} s ({result.aoi_source}; Gamma = {result.gamma:.3g})")
    click.echo(f"staleness X = {result.staleness:.4g}")
    click.echo(
        f"predicted error = {result.error:.3f} (10-90% interval {result.error_low:.3f}"
        f" to {result.error_high:.3f}, surrogate)"
    )
    if result.simulated_error is not None:
        click.echo(
            f"simulated error = {result.simulated_error:.4f} +- "
            f"{result.simulated_error_se:.4f} ({replicates} replicates)"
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
                line += f"; simulated {item.simulated_error:.3f} (gain {item.simulated_gain:+.3f})"
            if item.note:
                line += f"  note: {item.note}"
            click.echo(line)
    if plot_path is not None:
        click.echo(f"regime map written to {plot_path}")


def _plot_design(result, path: Path) -> None:
    import matplotlib.pyplot as plt

    from kinetrack import plots
    from kinetrack.diagnose import regime_points
    from kinetrack.surrogate import Surrogate

    band = Surrogate.load().access_band
    fig, ax = plt.subplots(figsize=(6, 4.4), constrained_layout=True)
    plots.regime_map(
        regime_points(),
        (band["interval_low"], band["interval_high"]),
        ax=ax,
        title=f"design: {result.limit}-limited",
    )
    plots.mark_design(ax, result.coverage, result.staleness, f"design (error {result.error:.2f})")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _clean(value: Any) -> Any:
    """JSON-safe: NaN to null, numpy scalars to Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@cli.command("design")
@scenario_options
@click.option("--target-error", type=float, required=True, help="error to reach [d_max]")
@click.option(
    "--vary",
    type=click.Choice(["n_robots", "comm_radius", "arena_side", "sense_radius"]),
    required=True,
)
@replicates_option
@seed_option
@json_option
@friendly_errors
def design_command(
    target_error: float, vary: str, replicates: int, seed: int, as_json: bool, **options: Any
) -> None:
    """Smallest (largest for arena_side) value of --vary reaching --target-error."""
    from kinetrack.diagnose import design

    scenario = scenario_from_flags(options)
    require_count("replicates", replicates)
    result = design(scenario, target_error, vary, replicates=replicates, seed=seed)
    if as_json:
        click.echo(json.dumps(_clean(result.to_dict()), indent=2))
        return
    if result.surrogate_value is not None:
        click.echo(
            f"surrogate: {vary} = {result.surrogate_value:g} (predicted error "
            f"{result.surrogate_error:.3f})"
        )
    else:
        click.echo(
            f"surrogate: no {vary} in [{result.allowed_range[0]:g}, "
            f"{result.allowed_range[1]:g}] reaches {target_error:g}"
        )
    for sim in result.simulations:
        click.echo(
            f"  simulated {vary} = {sim['value']:g}: error {sim['error']:.4f} +- "
            f"{sim['error_se']:.4f}"
        )
    click.echo(result.message)


TRACK_FIELDS = (
    "comm_radius",
    "sense_radius",
    "robot_speed",
    "target_speed",
    "protocol",
    "prior",
    "uninformed_error",
    "estimator",
    "obs_noise",
    "steady_fraction",
    "tau_fresh",
)


@cli.command("tracks")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--target-id", required=True, help="the id of the target's rows")
@click.option(
    "--arena-side",
    type=float,
    default=None,
    help="arena side [m] (default: the bounding box of all samples)",
)
@click.option("--dt", type=float, default=0.1, show_default=True, help="resampling step [s]")
@scenario_options(fields=TRACK_FIELDS, config=False)
@seed_option
@json_option
@friendly_errors
def tracks_command(
    path: Path,
    target_id: str,
    arena_side: float | None,
    dt: float,
    seed: int,
    as_json: bool,
    **options: Any,
) -> None:
    """Replay logged positions (t, id, x, y; CSV or Parquet) through sensing and exchange."""
    import pandas as pd

    from kinetrack import __version__
    from kinetrack.engine.simulate import scenario_record
    from kinetrack.tracks import analyze_tracks

    settings = given_flags(options)
    scenario, result, tracks = analyze_tracks(path, target_id, settings, dt, arena_side, seed)
    records = pd.DataFrame([{**scenario_record(scenario), **result.metrics}])
    summary = metric_summary(records)
    if as_json:
        payload = {
            **scenario_record(scenario),
            "file": str(path),
            "target_id": target_id,
            "origin": list(tracks.origin),
            **summary,
            "onsets": result.metrics["onsets"],
            "regime": regime_of(result.metrics["coverage"], result.metrics["staleness"]),
            "kinetrack_version": __version__,
        }
        click.echo(json.dumps(_clean(payload), indent=2))
        return
    click.echo(
        f"{path.name}: {scenario.n_robots} robots, {len(tracks.times)} samples every "
        f"{dt:g} s ({scenario.duration:g} s), arena {scenario.arena_side:g} m, mean "
        f"speeds v_r = {tracks.robot_speed:.3g}, v_t = {tracks.target_speed:.3g} m/s"
    )
    click.echo(f"encounter onsets in the window: {result.metrics['onsets']:.0f}")
    _print_run_table(scenario, 1, seed, summary, None)


@cli.command("animate")
@scenario_options
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="run.gif or run.mp4",
)
@seed_option
@click.option("--every", type=int, default=None, help="steps per frame (default ~120 frames)")
@click.option("--fps", type=int, default=20, show_default=True)
@friendly_errors
def animate_command(out: Path, seed: int, every: int | None, fps: int, **options: Any) -> None:
    """Animate one run: robots coloured by AoI, target, disks, encounter links, live AoI."""
    from kinetrack.animate import animate

    scenario = scenario_from_flags(options)
    path = animate(scenario, out, seed=seed, every=every, fps=fps)
    click.echo(f"animation written to {path}")


@cli.command("surrogate")
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="surrogate JSON to write (the shipped one is kinetrack/data/surrogate.json)",
)
@click.option(
    "--store",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("surrogate-store"),
    show_default=True,
    help="study stores (reused when present)",
)
@processes_option
@click.option("--replicates", type=int, default=None, help="override the factorial's 10")
@friendly_errors
def surrogate_command(out: Path, store: Path, workers: int | None, replicates: int | None) -> None:
    """Rebuild the design surrogate from the factorial studies (crw, lawnmower, CV)."""
    from kinetrack.surrogate import build_surrogate

    payload = build_surrogate(out, store, workers=workers, replicates=replicates)
    gamma = payload["gamma"]
    click.echo(
        f"surrogate written to {out}: Gamma fit R^2 (log) crw "
        f"{gamma['crw']['r2_log_gamma']:.3f}, lawnmower "
        f"{gamma['lawnmower']['r2_log_gamma']:.3f}; error model CV RMSE "
        f"{payload['error']['crw']['cv_rmse']:.3f}"
    )


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.4g}"


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: click's usage errors also become one line, exit 2."""
    try:
        code = cli.main(args=argv, prog_name="kinetrack", standalone_mode=False)
    except click.UsageError as exc:
        message = exc.format_message().replace("\n", " ")
        click.echo(f"error: {message} (see 'kinetrack {_command_of(exc)}--help')", err=True)
        sys.exit(2)
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        sys.exit(exc.exit_code)
    except (click.Abort, KeyboardInterrupt):
        click.echo("interrupted: finished runs are saved; the same command resumes", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


def _command_of(exc: click.UsageError) -> str:
    ctx = exc.ctx
    if ctx is None or ctx.parent is None:
        return ""
    return ctx.command_path.split(" ", 1)[1] + " " if " " in ctx.command_path else ""


if __name__ == "__main__":
    main()
