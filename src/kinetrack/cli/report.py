"""``kinetrack analyze`` and ``kinetrack reproduce``: analyses, figures and the report."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import click

from kinetrack.cli.options import (
    analysis_options,
    analysis_settings,
    apply,
    executor_options,
    friendly_errors,
    out_dir_option,
    processes_option,
    quiet_option,
)


@click.command("analyze")
@click.argument(
    "dirs", nargs=-1, required=True, metavar="STORE...", type=click.Path(path_type=Path)
)
@out_dir_option("report directory")
@apply(*analysis_options)
@friendly_errors({"directory": "store", "report directory": "--out"})
def analyze_command(dirs: tuple[Path, ...], out: Path, **settings: Any) -> None:
    """Analyse study stores DIR... and write figures, tables and the report to --out."""
    from kinetrack.report import analyze_stores

    start = time.monotonic()
    options = analysis_settings(**settings)
    report = analyze_stores(dirs, out, options=options, started=start)
    print_report_summary(report)


@click.command("reproduce")
@out_dir_option("report directory (its store/ is reused on a re-run)")
@click.option("--quick", is_flag=True, help="2 replicates, 100 s runs, coarser sweeps")
@click.option(
    "--extended",
    is_flag=True,
    help="also the studies beyond the paper and the factorial under other model readings",
)
@processes_option
@apply(*executor_options)
@quiet_option
@apply(*analysis_options)
@friendly_errors({"report directory": "--out", "directory": "store"})
def reproduce_command(
    out: Path,
    quick: bool,
    extended: bool,
    workers: int | None,
    executor: str,
    scheduler: str | None,
    quiet: bool,
    **settings: Any,
) -> None:
    """Run every study the paper needs, every analysis; write report.html and report.md."""
    from kinetrack.pipelines import reproduce

    report = reproduce(
        out,
        quick=quick,
        extended=extended,
        workers=workers,
        executor=executor,
        scheduler=scheduler,
        progress=not quiet,
        options=analysis_settings(**settings),
    )
    print_report_summary(report)


def print_report_summary(report) -> None:
    click.echo(
        f"report: {report.out / 'report.html'} and {report.out / 'report.md'} "
        f"({len(report.files)} files)"
    )
    for line in report.warnings:
        click.echo(f"warning: {line}")
    if report.differences:
        click.echo(f"{len(report.differences)} numbers differ from the paper's (both shown):")
        for line in report.differences:
            click.echo(f"  - {line}")
    elif report.compared == 0:  # none of the paper's studies: nothing to agree with
        click.echo("no number here has a value in the paper to compare with")
    else:
        click.echo(
            f"every compared number ({report.compared}) agrees with the paper within tolerance"
        )
