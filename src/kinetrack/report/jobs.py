"""The report's analyses as jobs: what each section needs, in the report's order.

A job runs one section (or a section and the small ones that share its data): it reads
the run tables of the studies it names, maybe a value another job found (the factorial's
access interval), runs its analyses, draws its figures and writes its tables, and returns
what it added (:class:`Fragment`). Jobs are independent of each other otherwise, so they
can run in worker processes (:mod:`kinetrack.report.schedule`) as soon as their studies
are complete, in any order; the report puts the fragments together in the plan's order,
so it is the same whichever way they ran.

The section modules are imported by a job when it runs, not by this module: a process
that only hands jobs to workers never loads matplotlib or the analyses.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import pandas as pd

from kinetrack.analysis.options import AnalysisOptions
from kinetrack.studies.catalog import EXTENDED_STUDIES, PAPER_STUDIES, READING_NAMES

ACCESS = "access"  # the job whose value is the factorial's access interval
REFERENCE = "reference"  # the job whose value is the empty-arena, homogeneous band


@dataclass(frozen=True)
class Job:
    """One unit of the report: ``run(report, inputs)`` adds sections to ``report`` and
    returns a value for the jobs that ``need`` it (or None).

    ``studies``: the run tables it reads; ``contacts``: the contact logs it reads;
    ``needs``: the keys of the jobs whose values it takes (they come earlier in a plan).
    """

    key: str
    run: Callable[..., Any]
    studies: tuple[str, ...]
    contacts: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()


@dataclass
class JobInputs:
    """What a job reads: the tables and logs of its studies, the analysis options, the
    incomplete studies (name -> "120 of 2560 runs") and the values of the jobs it needs."""

    tables: dict[str, pd.DataFrame]
    contacts: dict[str, pd.DataFrame]
    options: AnalysisOptions
    partial: dict[str, str] = field(default_factory=dict)
    values: dict[str, Any] = field(default_factory=dict)

    def mark(self, *names: str) -> str | None:
        """The partial-data mark of a section built from the studies ``names``."""
        texts = [f"{n}: {self.partial[n]}" for n in names if n in self.partial]
        return "; ".join(texts) or None


@dataclass
class Fragment:
    """What one job added to the report (the fields of
    :class:`~kinetrack.report.render.Report` it may touch) and the value it returned."""

    sections: list
    files: list[Path]
    differences: list[str]
    warnings: list[str]
    compared: int
    value: Any = None


def run_job(job: Job, inputs: JobInputs, out: Path, mark: str | None) -> Fragment:
    """Run ``job`` on ``inputs`` into the report directory ``out`` (``mark``: the text
    on every figure, for a quick report); this process draws its figures."""
    from kinetrack.report.render import Report

    report = Report(Path(out), mark=mark)
    value = job.run(report, inputs)
    return Fragment(
        report.sections, report.files, report.differences, report.warnings,
        report.compared, value,
    )  # fmt: skip


def worker_init() -> None:
    """Set up a worker of the report's own: the parent alone handles Ctrl-C, it ends
    without the interpreter's teardown, and it loads the sections before its first job."""
    import signal

    from kinetrack.studies.executors import skip_teardown

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    skip_teardown()
    load_sections()


SECTION_MODULES = (
    "kinetrack.report.sections",
    "kinetrack.report.extended",
    "kinetrack.report.maps",
    "kinetrack.report.failures",
)


def load_sections() -> None:
    """Import every section module (:data:`SECTION_MODULES`; a worker's first act, before
    its first job). In a worker process the garbage collector is paused while they load
    (:func:`~kinetrack.studies.executors.collector_paused`); a process that is not a
    worker is left as it was."""
    import importlib
    import multiprocessing

    from kinetrack.studies.executors import collector_paused

    missing = [name for name in SECTION_MODULES if name not in sys.modules]
    if not missing:
        return
    worker = multiprocessing.parent_process() is not None
    with collector_paused() if worker else contextlib.nullcontext():
        for name in missing:
            importlib.import_module(name)


# ---- the jobs --------------------------------------------------------------------------
def _factorial_means(inputs: JobInputs) -> pd.DataFrame:
    from kinetrack.analysis.tables import condition_means

    return condition_means(inputs.tables["factorial"], by=("condition", "protocol"))


FACTORIAL = {  # section -> (section title, section function, reads condition means, options)
    ACCESS: ("Access limit", "access_section", True, True),
    "predictive": ("Predictive validation", "predictive_section", True, True),
    "staleness": ("Staleness", "staleness_section", False, True),
    "encounter": ("Encounter lemma", "encounter_section", True, False),
}
"""The factorial's own sections (:mod:`kinetrack.report.sections`), in the report's order:
each reads the condition means or the runs, and some the analysis options."""

FACTORIAL_JOBS = {
    ACCESS: (ACCESS,),
    "predictive and staleness": ("predictive", "staleness"),
    "encounter": ("encounter",),
}
"""The jobs of the factorial's sections (:data:`FACTORIAL`), each making its sections in
the report's order. Predictive validation and staleness share one: both load
scikit-learn (0.7 s of CPU time in a process), which two jobs would load in two workers."""


def _factorial(report, inputs: JobInputs, keys: tuple[str, ...]):
    """Some of the factorial's sections (:data:`FACTORIAL_JOBS`); the access section's
    value is its interval."""
    from kinetrack.report import sections
    from kinetrack.report.render import guarded

    mark = inputs.mark("factorial")
    for key in keys:
        title, function, by_condition, optioned = FACTORIAL[key]
        data = _factorial_means(inputs) if by_condition else inputs.tables["factorial"]
        arguments = (data, inputs.options) if optioned else (data,)
        guarded(report, title, mark, getattr(sections, function), *arguments, mark)
    return report.access_interval


def _motion(report, inputs: JobInputs) -> None:
    from kinetrack.report.render import guarded
    from kinetrack.report.sections import motion_section

    report.access_interval = inputs.values.get(ACCESS)
    mark = inputs.mark("factorial", "factorial-lawnmower")
    runs = (inputs.tables["factorial"], inputs.tables["factorial-lawnmower"])
    guarded(
        report, "Robustness to the motion model", mark, motion_section, *runs, inputs.options,
        mark,
    )  # fmt: skip


def _geometry(report, inputs: JobInputs) -> None:
    from kinetrack.report.render import guarded
    from kinetrack.report.sections import geometry_section

    mark = inputs.mark("geometry")
    guarded(report, "Geometry limit", mark, geometry_section, inputs.tables["geometry"], mark)


SWEEPS = {  # study -> (figure and table name, section title)
    "base-sweeps": ("mechanism_sweeps", "Mechanism sweeps around the base condition"),
    "coverage-sweep": ("coverage_sweep", "Coverage sweep through the access transition"),
}


def _sweep(report, inputs: JobInputs) -> None:
    from kinetrack.report.render import guarded
    from kinetrack.report.sections import sweep_section

    (name,) = inputs.tables
    stem, title = SWEEPS[name]
    mark = inputs.mark(name)
    guarded(report, title, mark, sweep_section, inputs.tables[name], stem, title, mark)


def _reference(report, inputs: JobInputs):
    from kinetrack.analysis.access import access_band

    opts = inputs.options
    band = access_band(_factorial_means(inputs), n_boot=opts.n_boot, seed=opts.seed, exact=True)
    return band.interval


EXTENDED = {  # study -> (section title, section function's module and name, arguments)
    "heterogeneous": ("Mixed teams", "extended", "heterogeneous_section", ("opts", "reference")),
    "multi-target": ("Several targets", "extended", "multi_target_section", ("opts",)),
    "link-loss": ("Lossy links", "extended", "link_loss_section", ("contacts",)),
    "rendezvous": ("Rendezvous", "extended", "rendezvous_section", ("opts",)),
    "contacts": ("Contacts", "extended", "contacts_section", ("contacts",)),
    "obstacles": ("Caves and buildings", "maps", "obstacles_section", ("opts", "reference")),
    "failures": ("Robot failures", "failures", "failures_section", ()),
}
"""The studies beyond the paper with a section of their own, in the report's order; the
arguments their section takes after the run table (``contacts``: the study's contact log,
``reference``: the factorial's band, when the factorial is there)."""


def _extended(report, inputs: JobInputs) -> None:
    import importlib

    from kinetrack.report.render import guarded

    (name,) = inputs.tables
    title, module, function, wanted = EXTENDED[name]
    section = getattr(importlib.import_module(f"kinetrack.report.{module}"), function)
    given = {
        "opts": inputs.options,
        "reference": inputs.values.get(REFERENCE),
        "contacts": inputs.contacts.get(name),
    }
    arguments = [given[argument] for argument in wanted]
    mark = inputs.mark(name)
    guarded(report, title, mark, section, inputs.tables[name], *arguments, mark)


def _lineage(report, inputs: JobInputs) -> None:
    from kinetrack.report.extended import lineage_section

    lineage_section(report, inputs.tables["factorial"], inputs.mark("factorial"))


UNINFORMED = "uninformed"  # the paper's reading: the factorial and its lawnmower twin


def reading_studies(reading: str) -> tuple[str, str]:
    """The factorial and its lawnmower twin under ``reading``."""
    if reading == UNINFORMED:
        return "factorial", "factorial-lawnmower"
    return f"factorial-{reading}", f"factorial-lawnmower-{reading}"


def _readings_mark(inputs: JobInputs) -> str | None:
    names = [f"factorial-{r}" for r in READING_NAMES] + ["factorial-lawnmower"]
    names += [f"factorial-lawnmower-{r}" for r in READING_NAMES] + ["factorial"]
    return inputs.mark(*names)


def _reading(report, inputs: JobInputs):
    """The paper's conclusions under one reading that its factorial decides (the
    lawnmower twin's row is the readings job's: the twin runs later, and its row is
    quick); on partial data, a failure is handed on (the readings section then says what
    it lacks)."""
    from kinetrack.analysis.readings import factorial_conclusions

    (factorial,) = inputs.tables.values()
    opts = inputs.options
    try:
        return factorial_conclusions(
            factorial, coverage_threshold=opts.coverage_threshold, n_boot=opts.n_boot,
            seed=opts.seed,
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 (re-raised unless the data are partial)
        if _readings_mark(inputs) is None:
            raise
        return exc


def _show_readings(report, tables: dict, twins: dict, opts, partial: str | None) -> None:
    """The readings section: each reading's factorial rows (``tables``, reading -> rows
    or the failure its job handed on), then its lawnmower twin's row where the twin
    (``twins``, reading -> run table) is there."""
    from kinetrack.analysis.readings import stack_readings, with_lawnmower
    from kinetrack.report.extended import readings_section

    readings = {}
    for reading, table in tables.items():
        if isinstance(table, Exception):
            raise table
        twin = twins.get(reading)
        readings[reading] = with_lawnmower(table, twin, n_boot=opts.n_boot, seed=opts.seed)
    readings_section(report, stack_readings(readings), partial)


def _readings(report, inputs: JobInputs) -> None:
    from kinetrack.report.render import guarded

    tables = {key.removeprefix("reading "): value for key, value in inputs.values.items()}
    twins = {
        reading: inputs.tables[reading_studies(reading)[1]]
        for reading in tables
        if reading_studies(reading)[1] in inputs.tables
    }
    mark = _readings_mark(inputs)
    title = "The paper's conclusions under other model readings"
    guarded(report, title, mark, _show_readings, tables, twins, inputs.options, mark)


def _generic(report, inputs: JobInputs) -> None:
    from kinetrack.report.sections import generic_section

    report.access_interval = inputs.values.get(ACCESS)
    (name,) = inputs.tables
    generic_section(report, name, inputs.tables[name], inputs.mark(name))


# ---- the plan --------------------------------------------------------------------------
def report_plan(names: Collection[str], contacts: Collection[str] = ()) -> list[Job]:
    """The jobs of a report of the studies ``names`` (in their order; ``contacts``: those
    with a contact log), in the report's order: a job's needs come before it."""
    names = list(dict.fromkeys(names))
    present = set(names)
    factorial = "factorial" in present
    access = (ACCESS,) if factorial else ()
    jobs: list[Job] = []
    if factorial:
        jobs += [
            Job(key, partial(_factorial, keys=keys), ("factorial",))
            for key, keys in FACTORIAL_JOBS.items()
        ]
    if factorial and "factorial-lawnmower" in present:
        jobs.append(Job("motion", _motion, ("factorial", "factorial-lawnmower"), needs=access))
    if "geometry" in present:
        jobs.append(Job("geometry", _geometry, ("geometry",)))
    jobs += [Job(name, _sweep, (name,)) for name in SWEEPS if name in present]
    referenced = [n for n, spec in EXTENDED.items() if "reference" in spec[3] and n in present]
    if factorial and referenced:
        jobs.append(Job(REFERENCE, _reference, ("factorial",)))
    for name, (_, _, _, wanted) in EXTENDED.items():
        if name not in present or ("contacts" in wanted and name not in contacts):
            continue
        needs = (REFERENCE,) if factorial and "reference" in wanted else ()
        logs = (name,) if "contacts" in wanted else ()
        jobs.append(Job(name, _extended, (name,), contacts=logs, needs=needs))
    variants: set[str] = set()
    if factorial:  # else a reading's store gets the generic section
        variants = {n for r in READING_NAMES for n in reading_studies(r)}
    if factorial and any(f"factorial-{r}" in present for r in READING_NAMES):
        jobs.append(Job("lineage", _lineage, ("factorial",)))
        readings = [UNINFORMED] + [r for r in READING_NAMES if f"factorial-{r}" in present]
        for reading in readings:
            jobs.append(Job(f"reading {reading}", _reading, (reading_studies(reading)[0],)))
        twins = tuple(reading_studies(r)[1] for r in readings if reading_studies(r)[1] in present)
        needs = tuple(f"reading {r}" for r in readings)
        jobs.append(Job("readings", _readings, twins, needs=needs))
    for name in names:
        if name not in PAPER_STUDIES + EXTENDED_STUDIES and name not in variants:
            jobs.append(Job(f"study {name}", _generic, (name,), needs=access))
    return jobs
