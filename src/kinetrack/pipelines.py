"""Pipelines: the only code that drives studies from above. ``reproduce`` (every study the
paper needs, then the report), its quick variant, and the rebuild of the design surrogate.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kinetrack.analysis.options import AnalysisOptions
from kinetrack.studies.catalog import (
    EXTENDED_STUDIES,
    PAPER_STUDIES,
    QUICK_DURATION,
    QUICK_MARK,
    QUICK_REPLICATES,
    READING_NAMES,
    READING_STUDIES,
    get_study,
    prior_families,
    quick_variant,
    reading_variant,
)
from kinetrack.studies.executors import LocalExecutor, make_executor
from kinetrack.studies.spec import make_study

if TYPE_CHECKING:
    from kinetrack.report import Report

REPORT_WORKER = "kinetrack.report.jobs:load_sections"
"""What ``reproduce``'s workers load first, as soon as they start: the report's sections
(matplotlib, scipy), while this process still imports pandas and the store."""


def reproduce(
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = True,
    options: AnalysisOptions | None = None,
    extended: bool = False,
) -> Report:
    """Run (or reuse) every study the paper needs under ``out/store`` and build the report.

    ``extended`` adds the studies beyond the paper
    (:data:`~kinetrack.studies.catalog.EXTENDED_STUDIES`) and the factorial and its
    lawnmower twin under the other readings
    (:data:`~kinetrack.studies.catalog.READING_NAMES`), with a section each.
    ``workers``: processes that run the studies (default: every core) and, as many, the
    report's analyses and figures while later studies run (1: the report is made here,
    after the studies). Every check (options, executor, scheduler, the report directory,
    memory) is made before the first study starts.
    """
    start = time.monotonic()
    options = options or AnalysisOptions()
    pool = make_executor(
        executor, workers, scheduler, keep_alive=True, prepare=REPORT_WORKER, scratch=out
    )
    with pool:
        if isinstance(pool, LocalExecutor):
            pool.start()  # at most one worker per core before the memory check
        return _reproduce(out, pool, quick, extended, progress, options, start, workers)


def _reproduce(out, pool, quick, extended, progress, options, start, workers) -> Report:
    # imported once the workers are starting: this process's imports and theirs overlap
    import pandas as pd

    from kinetrack.analysis.options import check_connected_threshold
    from kinetrack.report import claim_report_dir, write_report
    from kinetrack.report.schedule import ReportJobs
    from kinetrack.studies.runner import check_study_memory, run_studies
    from kinetrack.studies.store import load_contacts

    studies = [get_study(name) for name in PAPER_STUDIES]
    if extended:
        studies += [get_study(name) for name in EXTENDED_STUDIES]
        studies += [
            reading_variant(get_study(name), reading)
            for name in READING_STUDIES
            for reading in READING_NAMES
        ]
    if quick:
        studies = [quick_variant(study) for study in studies]
    for study in studies:
        check_study_memory(study, getattr(pool, "workers", None) or 1)
    factorial = pd.DataFrame(
        [(c.index, c.scenario.coverage) for c in studies[0].iter_conditions()],
        columns=["condition", "coverage"],
    )
    check_connected_threshold(factorial, options.coverage_threshold)
    out = claim_report_dir(out)
    if quick:
        options = replace(options, n_boot=200)
    mark = QUICK_MARK if quick else None
    names = [study.name for study in studies]
    logged = [study.name for study in studies if study.contacts]
    tables = {}
    # each study's analyses and figures are made while the next study simulates: by the
    # studies' own local workers, or as many of the report's (one: the report runs here)
    report_workers = None if workers is None else (workers if workers > 1 else 0)
    shared = pool.process_pool() if isinstance(pool, LocalExecutor) else None
    if shared is not None:
        report_workers = pool.workers
    with ReportJobs(
        out, names, contacts=logged, options=options, mark=mark, workers=report_workers,
        pool=shared,
    ) as jobs:  # fmt: skip
        for family in prior_families(studies):  # a reading of the prior shares its runs
            stores = [out / "store" / (f"{s.name}-quick" if quick else s.name) for s in family]
            ran = run_studies(family, stores, pool, progress=progress)
            for study, store, table in zip(family, stores, ran, strict=True):
                tables[study.name] = table
                jobs.add(study.name, table, load_contacts(store) if study.contacts else None)
        fragments = jobs.finish()
    tables = {name: tables[name] for name in names}
    notes = [
        f"Studies run into {out / 'store'}: "
        + ", ".join(f"{n} ({len(t)} runs)" for n, t in tables.items())
        + "."
    ]
    if quick:
        notes.append(
            f"QUICK MODE: {QUICK_REPLICATES} replicates, {QUICK_DURATION:g} s runs and "
            "every other sweep value; numbers are noisier than the full study's."
        )
    return write_report(out, tables, fragments, started=start, notes=notes, mark=mark)


SURROGATE_STUDIES = {  # surrogate part -> (bundled study, changes to its base)
    "crw": ("factorial", {}),
    "lawnmower": ("factorial-lawnmower", {}),
    "constant_velocity": ("factorial", {"estimator": "constant_velocity"}),
}


def build_surrogate(
    out: str | Path,
    store: str | Path,
    workers: int | None = None,
    replicates: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or reuse, under ``store``) the factorial studies and write the surrogate JSON."""
    from kinetrack._version import __version__
    from kinetrack.analysis.access import access_band
    from kinetrack.analysis.tables import condition_means
    from kinetrack.design.surrogate import fit_error_model, fit_gamma
    from kinetrack.outputs import check_output_file, write_text
    from kinetrack.studies.runner import run_study

    out = check_output_file(Path(out), (".json",), "out")
    studies = {}
    for part, (name, changes) in SURROGATE_STUDIES.items():
        data = get_study(name).canonical()
        data["base"] = {**data["base"], **changes}
        if changes:
            data["name"] = f"{name}-{part}"
        if replicates is not None:
            data["replicates"] = replicates
        studies[part] = make_study(data)
    means = {}
    for part, study in studies.items():
        runs = run_study(study, Path(store) / study.name, workers=workers, progress=progress)
        means[part] = condition_means(runs)
    band = access_band(means["crw"], n_boot=200)
    points = means["crw"][
        ["n_robots", "arena_side", "comm_radius", "target_speed", "coverage", "staleness", "error"]
    ]
    payload = {
        "kinetrack_version": __version__,
        "built_from": {p: SURROGATE_STUDIES[p][0] for p in SURROGATE_STUDIES},
        "replicates": int(replicates or get_study("factorial").replicates),
        "gamma": {"crw": fit_gamma(means["crw"]), "lawnmower": fit_gamma(means["lawnmower"])},
        "error": {
            "crw": fit_error_model(means["crw"]),
            "constant_velocity": fit_error_model(means["constant_velocity"]),
        },
        "access_band": {
            "midpoint": band.midpoint,
            "band_low": band.band[0],
            "band_high": band.band[1],
            "interval_low": band.interval[0],
            "interval_high": band.interval[1],
        },
        "factorial_points": points.round(6).to_dict(orient="list"),
    }
    write_text(out, json.dumps(payload, indent=1))
    return payload
