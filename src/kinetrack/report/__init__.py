"""The report: every analysis of docs/model.md section 11 the available study tables allow,
with figures (PNG and SVG), Tables 1 to 3 (CSV and Markdown, the paper's values beside
ours), ``report.md`` and a self-contained ``report.html``.

Data flow: run tables -> condition means -> analyses -> tidy results -> figures/tables.
:mod:`~kinetrack.report.jobs` says which sections the tables allow, in the report's
order, and :mod:`~kinetrack.report.schedule` runs them (in worker processes, each as soon
as its studies are complete); :mod:`~kinetrack.report.sections` and its siblings hold the
sections; :mod:`~kinetrack.report.render` writes the files.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from kinetrack.analysis.options import AnalysisOptions
from kinetrack.analysis.tables import SUMMARY_COLUMNS
from kinetrack.config import ConfigError
from kinetrack.outputs import claim_directory
from kinetrack.report.jobs import Fragment
from kinetrack.report.render import Report, Section, write_documents
from kinetrack.report.schedule import ReportJobs

MARKER = ".kinetrack-report"
POOL_FROM = 3
"""Studies from which a report runs its jobs in worker processes by default: a pool's
start (about a second per worker) pays only for the dozens of figures of several studies."""


def report_workers(names: Sequence[str]) -> int | None:
    """The default job workers for a report of the studies ``names``: every core (None)
    from :data:`POOL_FROM` studies on, else 0 (run in this process)."""
    return None if len(names) >= POOL_FROM else 0


def claim_report_dir(out: str | Path) -> Path:
    """Make ``out`` a report directory, refusing one that holds anything else."""
    return claim_directory(out, MARKER, "report", param="report directory")


def build_report(
    tables: dict[str, pd.DataFrame],
    out: str | Path,
    *,
    started: float | None = None,
    options: AnalysisOptions | None = None,
    notes: list[str] | None = None,
    partial: dict[str, str] | None = None,
    contacts: dict[str, pd.DataFrame] | None = None,
    mark: str | None = None,
    workers: int | None = None,
) -> Report:
    """Run every analysis the available studies allow and write the report under ``out``.

    ``tables`` maps a study name (``factorial``, ``factorial-lawnmower``, ``geometry``,
    ``base-sweeps``, ``coverage-sweep``, or any other) to its run table. ``partial``
    maps the name of an incomplete study to a description (``"120 of 2560 runs"``); every
    section, table and figure built from it is marked. ``started`` is a
    ``time.monotonic()`` reading; the report's wall time runs from it to the writing.
    ``mark`` (``"quick: 2 replicates, 100 s runs"``) goes on every figure.
    ``workers``: processes that run the analyses and draw the figures
    (:class:`~kinetrack.report.schedule.ReportJobs`; 0 runs them here); by default every
    core for a report of :data:`POOL_FROM` studies or more, else none.
    """
    from kinetrack.analysis.options import check_connected_threshold

    opts = options or AnalysisOptions()
    contacts = contacts or {}
    if "factorial" in tables:  # before anything is written
        check_connected_threshold(tables["factorial"], opts.coverage_threshold)
    out = claim_report_dir(out)
    count = workers if workers is not None else report_workers(list(tables))
    with ReportJobs(
        out, list(tables), contacts=list(contacts), options=opts, partial=partial, mark=mark,
        workers=count,
    ) as jobs:  # fmt: skip
        for name, table in tables.items():
            jobs.add(name, table, contacts.get(name))
        fragments = jobs.finish()
    return write_report(
        out, tables, fragments, started=started, notes=notes, partial=partial, mark=mark
    )


def write_report(
    out: Path,
    tables: dict[str, pd.DataFrame],
    fragments: list[Fragment],
    *,
    started: float | None = None,
    notes: list[str] | None = None,
    partial: dict[str, str] | None = None,
    mark: str | None = None,
) -> Report:
    """Put the jobs' ``fragments`` (in the plan's order) together and write ``report.md``
    and ``report.html`` under the claimed report directory ``out``."""
    from kinetrack._version import __version__

    report = Report(Path(out), mark=mark)
    report.warnings += [f"study {n} is incomplete: {t}" for n, t in (partial or {}).items()]
    for fragment in fragments:
        report.sections += fragment.sections
        report.files += fragment.files
        report.differences += fragment.differences
        report.warnings += fragment.warnings
        report.compared += fragment.compared
    wall = time.monotonic() - started if started is not None else None
    write_documents(report, tables, __version__, wall, notes or [])
    return report


def analyze_stores(
    directories: Sequence[str | Path],
    out: str | Path,
    *,
    options: AnalysisOptions | None = None,
    started: float | None = None,
) -> Report:
    """Analyse study stores (complete or not) and write the report to ``out``.

    Refuses two stores of the same study name, a store with no finished run, and a store
    named like a bundled study that holds another definition. Incomplete stores are
    analysed and marked; unreadable part files are skipped and listed as warnings.
    """
    from kinetrack.studies.catalog import QUICK_MARK, QUICK_PREFIX
    from kinetrack.studies.store import load_contacts, load_results, saved_study
    from kinetrack.studies.tasks import design_coverage

    tables: dict[str, pd.DataFrame] = {}
    contacts: dict[str, pd.DataFrame] = {}
    partial: dict[str, str] = {}
    where: dict[str, Path] = {}
    warnings: list[str] = []
    quick = False
    for directory in map(Path, directories):
        study = saved_study(directory)
        if study.name in where:
            raise ConfigError(
                f"directory {str(directory)!r} holds study {study.name!r}, as does "
                f"{str(where[study.name])!r}; analyse one store per study",
                param="directory",
            )
        _check_bundled(study, directory)
        unreadable: list[Path] = []
        table = load_results(directory, unreadable)
        warnings += [f"{path} cannot be read and was skipped" for path in unreadable]
        if table.empty:
            damaged = (
                f" it can read: {len(unreadable)} file(s) cannot be read "
                f"({', '.join(path.name for path in unreadable)}); `kinetrack study run` on "
                "its study moves them aside and computes their runs again"
                if unreadable
                else " yet"
            )
            raise ConfigError(
                f"directory {str(directory)!r} holds no finished runs{damaged}",
                param="directory",
            )
        where[study.name] = directory
        quick |= study.description.startswith(QUICK_PREFIX)
        tables[study.name] = table
        if study.contacts:
            contacts[study.name] = load_contacts(directory)
        inside, outside = design_coverage(study, table["run_id"])
        if inside < study.n_runs or outside:  # the run ids, not a row count, say complete
            text = f"{inside} of {study.n_runs} runs"
            partial[study.name] = text + (f", {outside} not of its design" if outside else "")
    report = build_report(
        tables, out, started=started, options=options, partial=partial, contacts=contacts,
        mark=QUICK_MARK if quick else None,
    )  # fmt: skip
    report.warnings += warnings
    return report


def _check_bundled(study, directory: Path) -> None:
    """A store named like a bundled study must hold it (or its quick or replicate
    variant): its sections assume the bundled design."""
    from kinetrack.studies.catalog import BUNDLED, get_study, quick_variant

    if study.name not in BUNDLED:
        return
    bundled = get_study(study.name)
    variants = (bundled, quick_variant(bundled))
    same = [
        v.with_replicates(study.replicates).canonical() | {"description": study.description}
        == study.canonical()
        for v in variants
    ]
    if not any(same):
        raise ConfigError(
            f"directory {str(directory)!r} holds a study named {study.name!r} that is not "
            "the bundled one; its sections need the bundled design",
            param="directory",
        )


__all__ = [
    "SUMMARY_COLUMNS",
    "AnalysisOptions",
    "Report",
    "Section",
    "analyze_stores",
    "build_report",
    "claim_report_dir",
]
