"""The report: every analysis of docs/model.md section 11 the available study tables allow,
with figures (PNG and SVG), Tables 1 to 3 (CSV and Markdown, the paper's values beside
ours), ``report.md`` and a self-contained ``report.html``.

Data flow: run tables -> condition means -> analyses -> tidy results -> figures/tables.
:mod:`~kinetrack.report.sections` has one function per study;
:mod:`~kinetrack.report.render` writes the files.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from kinetrack.analysis.access import access_band
from kinetrack.analysis.options import AnalysisOptions
from kinetrack.analysis.staleness import check_connected_threshold
from kinetrack.analysis.tables import condition_means
from kinetrack.config import ConfigError
from kinetrack.outputs import claim_directory
from kinetrack.report.extended import (
    contacts_section,
    heterogeneous_section,
    lineage_section,
    link_loss_section,
    multi_target_section,
    readings_section,
    rendezvous_section,
)
from kinetrack.report.failures import failures_section
from kinetrack.report.figures import FigureWriter
from kinetrack.report.maps import obstacles_section
from kinetrack.report.render import Report, Section, guarded, write_documents
from kinetrack.report.sections import (
    SUMMARY_COLUMNS,
    factorial_sections,
    generic_section,
    geometry_section,
    motion_section,
    sweep_section,
)
from kinetrack.studies.catalog import EXTENDED_STUDIES, PAPER_STUDIES, READING_NAMES

MARKER = ".kinetrack-report"
FIGURE_POOL_FROM = 3
"""Studies from which a report writes its figures in worker processes by default: a
pool's start (about a second) pays only for the dozens of figures of several studies."""


def _figure_workers(tables: dict) -> int | None:
    """The default figure workers for a report of ``tables``: every core (None) from
    :data:`FIGURE_POOL_FROM` studies on, else 0 (written in this process)."""
    return None if len(tables) >= FIGURE_POOL_FROM else 0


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
    figure_workers: int | None = None,
) -> Report:
    """Run every analysis the available studies allow and write the report under ``out``.

    ``tables`` maps a study name (``factorial``, ``factorial-lawnmower``, ``geometry``,
    ``base-sweeps``, ``coverage-sweep``, or any other) to its run table. ``partial``
    maps the name of an incomplete study to a description (``"120 of 2560 runs"``); every
    section, table and figure built from it is marked. ``started`` is a
    ``time.monotonic()`` reading; the report's wall time runs from it to the writing.
    ``mark`` (``"quick: 2 replicates, 100 s runs"``) goes on every figure.
    ``figure_workers``: processes that write the figures while the analyses go on
    (:class:`~kinetrack.report.figures.FigureWriter`; 0 writes them here); by default
    every core for a report of :data:`FIGURE_POOL_FROM` studies or more, else none.
    """
    from kinetrack._version import __version__

    opts = options or AnalysisOptions()
    partial = partial or {}
    if "factorial" in tables:  # before anything is written
        check_connected_threshold(tables["factorial"], opts.coverage_threshold)
    report = Report(claim_report_dir(out), mark=mark)
    report.warnings += [f"study {name} is incomplete: {text}" for name, text in partial.items()]

    def mark(*names: str) -> str | None:
        texts = [f"{n}: {partial[n]}" for n in names if n in partial]
        return "; ".join(texts) or None

    workers = figure_workers if figure_workers is not None else _figure_workers(tables)
    with FigureWriter(workers) as report.figures:
        if "factorial" in tables:
            factorial_sections(report, tables["factorial"], opts, mark("factorial"))
        if "factorial" in tables and "factorial-lawnmower" in tables:
            both = mark("factorial", "factorial-lawnmower")
            runs = (tables["factorial"], tables["factorial-lawnmower"], opts, both)
            guarded(report, "Robustness to the motion model", both, motion_section, *runs)
        if "geometry" in tables:
            partial_geometry = mark("geometry")
            geometry = (tables["geometry"], partial_geometry)
            guarded(report, "Geometry limit", partial_geometry, geometry_section, *geometry)
        for name, stem, title in (
            ("base-sweeps", "mechanism_sweeps", "Mechanism sweeps around the base condition"),
            ("coverage-sweep", "coverage_sweep", "Coverage sweep through the access transition"),
        ):
            if name in tables:
                guarded(
                    report, title, mark(name), sweep_section, tables[name], stem, title, mark(name)
                )
        _extended_sections(report, tables, contacts or {}, opts, mark)
        readings = set()
        if "factorial" in tables:  # else a reading's store gets the generic section
            readings = {f"factorial-{r}" for r in READING_NAMES}
            readings |= {f"factorial-lawnmower-{r}" for r in READING_NAMES}
        for name, runs in tables.items():
            if name not in PAPER_STUDIES + EXTENDED_STUDIES and name not in readings:
                generic_section(report, name, runs, mark(name))
    report.figures = None
    wall = time.monotonic() - started if started is not None else None
    write_documents(report, tables, __version__, wall, notes or [])
    return report


def _extended_sections(report, tables, contacts, opts, mark) -> None:
    """The sections of the studies beyond the paper that ``tables`` holds."""
    reference = None  # the empty-arena, homogeneous access band, fitted once
    if "factorial" in tables and ("heterogeneous" in tables or "obstacles" in tables):
        means = condition_means(tables["factorial"])
        reference = access_band(means, n_boot=opts.n_boot, seed=opts.seed, exact=True).interval
    if "heterogeneous" in tables:
        guarded(
            report, "Mixed teams", mark("heterogeneous"), heterogeneous_section,
            tables["heterogeneous"], opts, reference, mark("heterogeneous"),
        )  # fmt: skip
    if "multi-target" in tables:
        guarded(
            report, "Several targets", mark("multi-target"), multi_target_section,
            tables["multi-target"], opts, mark("multi-target"),
        )  # fmt: skip
    if "link-loss" in tables and "link-loss" in contacts:
        guarded(
            report, "Lossy links", mark("link-loss"), link_loss_section,
            tables["link-loss"], contacts["link-loss"], mark("link-loss"),
        )  # fmt: skip
    if "rendezvous" in tables:
        guarded(
            report, "Rendezvous", mark("rendezvous"), rendezvous_section,
            tables["rendezvous"], opts, mark("rendezvous"),
        )  # fmt: skip
    if "contacts" in tables and "contacts" in contacts:
        guarded(
            report, "Contacts", mark("contacts"), contacts_section,
            tables["contacts"], contacts["contacts"], mark("contacts"),
        )  # fmt: skip
    if "obstacles" in tables:
        guarded(
            report, "Caves and buildings", mark("obstacles"), obstacles_section,
            tables["obstacles"], opts, reference, mark("obstacles"),
        )  # fmt: skip
    if "failures" in tables:
        guarded(
            report, "Robot failures", mark("failures"), failures_section, tables["failures"],
            mark("failures"),
        )  # fmt: skip
    if "factorial" in tables and any(f"factorial-{r}" in tables for r in READING_NAMES):
        lineage_section(report, tables["factorial"], mark("factorial"))
        names = [r for r in READING_NAMES if f"factorial-{r}" in tables]
        factorials = {"uninformed": tables["factorial"]}
        factorials |= {r: tables[f"factorial-{r}"] for r in names}
        lawnmowers = {"uninformed": tables.get("factorial-lawnmower")}
        lawnmowers |= {r: tables.get(f"factorial-lawnmower-{r}") for r in names}
        lawnmowers = {k: v for k, v in lawnmowers.items() if v is not None}
        marks = [f"factorial-{r}" for r in names] + ["factorial-lawnmower"]
        marks += [f"factorial-lawnmower-{r}" for r in names] + ["factorial"]
        guarded(
            report, "The paper's conclusions under other model readings", mark(*marks),
            readings_section, factorials, lawnmowers, opts, mark(*marks),
        )  # fmt: skip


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
            raise ConfigError(
                f"directory {str(directory)!r} holds no finished runs yet", param="directory"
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
