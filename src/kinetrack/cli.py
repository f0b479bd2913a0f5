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

from kinetrack.config import FIELD_NAMES, ConfigError, Scenario, load_scenario, make_scenario

FLAG_TYPES = {int: int, float: float}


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


def scenario_options(func: Callable) -> Callable:
    """Add ``--config FILE`` and one flag per scenario field (``--n-robots`` ...).

    Flags take text and are validated by the Scenario model, so every bad value gets the
    same message form as a bad file entry.
    """
    for name in reversed(FIELD_NAMES):
        info = Scenario.model_fields[name]
        default = info.default
        func = click.option(
            f"--{name.replace('_', '-')}",
            name,
            type=str,
            default=None,
            help=f"{info.description} (default {default})",
        )(func)
    return click.option(
        "--config",
        "config",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help="scenario file (TOML, YAML or JSON); flags override it",
    )(func)


def scenario_from_flags(options: dict[str, Any]) -> Scenario:
    """Build the scenario from ``--config`` and the field flags that were given."""
    given = {name: options.pop(name) for name in FIELD_NAMES}
    given = {k: v for k, v in given.items() if v is not None}
    if given.get("tau_fresh", "").lower() in ("none", "default"):
        given["tau_fresh"] = None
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
@click.option("--replicates", type=int, default=10, show_default=True, help="independent runs")
@click.option("--seed", type=int, default=2026, show_default=True, help="study seed")
@click.option("--workers", type=int, default=None, help="threads (default: all cores)")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object")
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
    if replicates < 1:
        raise ConfigError(f"replicates must be >= 1 (got {replicates})")
    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be >= 1 (got {workers})")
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
@click.option("--replicates", type=int, default=None, help="override the replicate count")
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
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="store directory (re-run the same command to resume)",
)
@click.option("--workers", type=int, default=None, help="worker processes (default all cores)")
@click.option(
    "--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True
)
@click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
@click.option("--replicates", type=int, default=None, help="override the replicate count")
@click.option("--quiet", is_flag=True, help="no progress output")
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
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="report directory",
)
@friendly_errors
def analyze_command(dirs: tuple[Path, ...], out: Path) -> None:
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
    report = build_report(tables, out, wall_seconds=time.monotonic() - start)
    _print_report_summary(report)


@cli.command("reproduce")
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="report directory (its store/ is reused on a re-run)",
)
@click.option("--quick", is_flag=True, help="2 replicates, 100 s runs, coarser sweeps")
@click.option("--workers", type=int, default=None, help="worker processes (default all cores)")
@click.option(
    "--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True
)
@click.option("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
@click.option("--quiet", is_flag=True, help="no progress output")
@friendly_errors
def reproduce_command(
    out: Path, quick: bool, workers: int | None, executor: str, scheduler: str | None, quiet: bool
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
    except click.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


def _command_of(exc: click.UsageError) -> str:
    ctx = exc.ctx
    if ctx is None or ctx.parent is None:
        return ""
    return ctx.command_path.split(" ", 1)[1] + " " if " " in ctx.command_path else ""


if __name__ == "__main__":
    main()
