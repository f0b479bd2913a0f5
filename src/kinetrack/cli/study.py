"""``kinetrack study list | show | run``."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import click

from kinetrack.cli.options import (
    COUNT,
    apply,
    executor_options,
    friendly_errors,
    out_dir_option,
    override_replicates_option,
    processes_option,
    quiet_option,
    readable_seconds,
)

SHOWN_CONDITIONS = 40


@click.group("study")
def study_group() -> None:
    """List, inspect and run studies (the paper's, or your own study files)."""


@study_group.command("list")
@friendly_errors()
def study_list() -> None:
    """The bundled studies with their sizes."""
    from kinetrack.studies.catalog import list_studies

    for study in list_studies():
        click.echo(
            f"{study.name:<20} {study.n_conditions:>4} conditions x {len(study.protocols)} "
            f"protocols x {study.replicates} replicates = {study.n_runs:>5} runs   "
            f"{study.description}"
        )


def _shown(value) -> str:
    """A condition's field for the table: groups as ``name count x v m/s r_c m``."""
    if isinstance(value, tuple) and value and hasattr(value[0], "count"):
        return "; ".join(
            f"{g.name} {g.count} x {g.robot_speed:g} m/s r_c {g.comm_radius:.3g} m" for g in value
        )
    return str(value)


@study_group.command("show")
@click.argument("study")
@override_replicates_option
@click.option("--workers", type=COUNT, default=None, help="cores for the time estimate")
@click.option(
    "--all", "show_all", is_flag=True, help=f"list every condition, not {SHOWN_CONDITIONS}"
)
@friendly_errors()
def study_show(study: str, replicates: int | None, workers: int | None, show_all: bool) -> None:
    """Conditions, runs and estimated time of STUDY (a bundled name or a file)."""
    from kinetrack.studies.executors import default_workers
    from kinetrack.studies.runner import estimate_seconds, resolve_study

    spec = resolve_study(study, replicates)
    cores = workers or default_workers()
    click.echo(f"study {spec.name}: {spec.description}")
    click.echo(
        f"seed {spec.seed}, protocols {', '.join(spec.protocols)}, {spec.replicates} replicates"
    )
    click.echo(
        f"{spec.n_conditions} conditions, {spec.n_runs} runs; estimated "
        f"{readable_seconds(estimate_seconds(spec, cores))} on {cores} cores"
    )
    varied = spec.varied_fields
    click.echo(f"{'#':>4} {'group':<22}" + "".join(f" {k:>13}" for k in varied) + f" {'Lambda':>8}")
    shown = spec.iter_conditions()
    if not show_all:
        shown = itertools.islice(shown, SHOWN_CONDITIONS)
    for cond in shown:
        values = "".join(f" {_shown(getattr(cond.scenario, k)):>13}" for k in varied)
        click.echo(f"{cond.index:>4} {cond.group:<22}{values} {cond.scenario.coverage:>8.3f}")
    if not show_all and spec.n_conditions > SHOWN_CONDITIONS:
        click.echo(f"... and {spec.n_conditions - SHOWN_CONDITIONS} more (--all lists them)")


@study_group.command("run")
@click.argument("study")
@out_dir_option("store directory (re-run the same command to resume)")
@processes_option
@apply(*executor_options)
@override_replicates_option
@quiet_option
@friendly_errors({"directory": "--out"})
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
