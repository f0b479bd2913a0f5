"""The report's jobs (report/jobs.py, report/schedule.py): a plan in the report's order,
each job started as soon as its studies (and the values it needs) are there, and the same
report whether the jobs ran in worker processes or here."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from PIL import Image

import kinetrack
from kinetrack.analysis.options import AnalysisOptions
from kinetrack.pipelines import REPORT_WORKER
from kinetrack.report import build_report
from kinetrack.report.jobs import ACCESS, REFERENCE, report_plan
from kinetrack.report.schedule import ReportJobs
from kinetrack.studies.catalog import EXTENDED_STUDIES, PAPER_STUDIES

PAPER_JOBS = [
    "access", "predictive and staleness", "encounter", "motion", "geometry", "base-sweeps",
    "coverage-sweep",
]  # fmt: skip


def test_the_plan_keeps_the_reports_order_and_puts_needs_first():
    assert [job.key for job in report_plan(PAPER_STUDIES)] == PAPER_JOBS
    names = [*PAPER_STUDIES, *EXTENDED_STUDIES, "factorial-flood", "mine"]
    plan = report_plan(names, contacts=["link-loss"])
    keys = [job.key for job in plan]
    for position, job in enumerate(plan):
        assert all(keys.index(need) < position for need in job.needs), job.key
    assert "contacts" not in keys  # its section needs the contact log
    assert keys[-5:] == [
        "lineage", "reading uninformed", "reading flood", "readings", "study mine",
    ]  # fmt: skip
    by_key = {job.key: job for job in plan}
    assert by_key["obstacles"].needs == (REFERENCE,) and by_key["study mine"].needs == (ACCESS,)
    assert by_key["reading flood"].studies == ("factorial-flood",)  # no lawnmower twin here
    # a reading's job waits for its factorial alone; the readings job reads the twins
    assert by_key["reading uninformed"].studies == ("factorial",)
    assert by_key["readings"].studies == ("factorial-lawnmower",)
    assert by_key["readings"].needs == ("reading uninformed", "reading flood")
    # without the factorial nothing needs its band, and a reading gets a section of its own
    alone = report_plan(["heterogeneous", "factorial-flood"])
    assert [(j.key, j.needs) for j in alone] == [
        ("heterogeneous", ()), ("study factorial-flood", ()),
    ]  # fmt: skip


@pytest.fixture(scope="module")
def paper_tables(quick_extended_report):
    stores = quick_extended_report / "store"
    return {name: kinetrack.load_results(stores / f"{name}-quick") for name in PAPER_STUDIES}


def _started_keys(jobs: ReportJobs, count: int) -> list[str]:
    """The keys of the first ``count`` jobs handed out (waiting up to a minute for them)."""
    deadline = time.monotonic() + 60.0
    while len(jobs.started) < count and time.monotonic() < deadline:
        time.sleep(0.01)
    return [key for key, _ in jobs.started]


def test_jobs_start_as_soon_as_their_studies_are_there(paper_tables, tmp_path):
    options = AnalysisOptions(n_boot=20)
    plan = {job.key: job for job in report_plan(PAPER_STUDIES)}
    with ReportJobs(tmp_path, PAPER_STUDIES, options=options, workers=2) as jobs:
        jobs.add("factorial", paper_tables["factorial"])
        # two workers: the two earliest jobs of the plan, before any other table is here
        assert _started_keys(jobs, 2)[:2] == PAPER_JOBS[:2]
        with pytest.raises(ValueError, match="no run table was added for study"):
            jobs.finish()
        for name in ("geometry", "factorial-lawnmower", "base-sweeps", "coverage-sweep"):
            jobs.add(name, paper_tables[name])
        fragments = jobs.finish()
    started = jobs.started
    assert sorted(key for key, _ in started) == sorted(PAPER_JOBS)
    for key, present in started:  # no job started before its studies and needs were there
        assert set(plan[key].studies) <= set(present), key
        needed = [k for k, _ in started[: [k for k, _ in started].index(key)]]
        assert set(plan[key].needs) <= set(needed), key
    shared = PAPER_JOBS.index("predictive and staleness")  # one job, both sections in order
    titles = [s.title for s in fragments[shared].sections]
    assert len(titles) == 2 and titles[0].startswith("Predictive validation"), titles
    assert titles[1].startswith("Staleness"), titles
    assert [len(f.sections) for i, f in enumerate(fragments) if i != shared] == [1] * (
        len(PAPER_JOBS) - 1
    )
    motion = fragments[PAPER_JOBS.index("motion")]
    assert motion.sections[0].title == "Robustness to structured search motion"


def test_workers_write_the_report_this_process_would(paper_tables, tmp_path):
    options = AnalysisOptions(n_boot=30)
    tables = {n: paper_tables[n] for n in ("factorial", "factorial-lawnmower", "geometry")}
    reports = {
        workers: build_report(tables, tmp_path / str(workers), options=options, workers=workers)
        for workers in (2, 0)
    }
    there, here = reports[2], reports[0]
    assert [s.title for s in there.sections] == [s.title for s in here.sections]
    assert [s.text for s in there.sections] == [s.text for s in here.sections]
    assert there.differences == here.differences and there.compared == here.compared
    assert [p.relative_to(tmp_path / "2") for p in there.files] == [
        p.relative_to(tmp_path / "0") for p in here.files
    ]
    for csv in sorted((tmp_path / "0" / "tables").glob("*.csv")):
        pd.testing.assert_frame_equal(
            pd.read_csv(tmp_path / "2" / "tables" / csv.name), pd.read_csv(csv)
        )
    for name in ("regime_map.png", "motion_robustness.png"):
        pixels = [
            np.asarray(Image.open(tmp_path / w / "figures" / name).convert("RGB"))
            for w in ("2", "0")
        ]
        np.testing.assert_array_equal(pixels[0], pixels[1])


def test_a_script_without_a_main_guard_still_gets_its_report(quick_extended_report, tmp_path):
    """Spawned workers import the script that starts them; one that builds a report at
    import (no ``if __name__ == "__main__"``) breaks their start. The jobs then run in
    the script's own process, and the report is the same."""
    import subprocess
    import sys

    stores = [quick_extended_report / "store" / f"{n}-quick" for n in PAPER_STUDIES[2:]]
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from kinetrack.report import analyze_stores\n"
        f"analyze_stores({[str(s) for s in stores]!r}, {str(tmp_path / 'report')!r})\n"
    )
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    figures = sorted(p.name for p in (tmp_path / "report" / "figures").glob("*.png"))
    assert figures == ["coverage_sweep.png", "geometry_saturation.png", "mechanism_sweeps.png"]


def test_jobs_on_a_pipelines_own_workers(paper_tables, tmp_path):
    """A pipeline's kept workers make the report too (no other processes start), the same
    report as here, and the pool outlives the jobs for its owner to stop."""
    from kinetrack.studies.executors import LocalExecutor

    names = ["geometry", "coverage-sweep"]
    assert LocalExecutor(1, keep_alive=True).process_pool() is None
    assert LocalExecutor(2).process_pool() is None  # a pool not kept is not lent either
    with LocalExecutor(2, keep_alive=True) as executor:
        shared = executor.process_pool()
        with ReportJobs(tmp_path / "shared", names, workers=2, pool=shared) as jobs:
            for name in names:
                jobs.add(name, paper_tables[name])
            there = jobs.finish()
        assert sorted(key for key, _ in jobs.started) == sorted(names)
        assert shared.submit(os.getpid).result(timeout=60) != os.getpid()  # still running
    with ReportJobs(tmp_path / "here", names, workers=0) as jobs:
        for name in names:
            jobs.add(name, paper_tables[name])
        here = jobs.finish()
    assert [[s.text for s in f.sections] for f in there] == [
        [s.text for s in f.sections] for f in here
    ]


def _mark_prepared() -> None:
    from pathlib import Path

    (Path(os.environ["KINETRACK_TEST_PREPARED"]) / str(os.getpid())).write_text("")


def _fail_to_prepare() -> None:
    raise RuntimeError("not prepared")


def _sections_loaded() -> bool:
    return "kinetrack.report.sections" in sys.modules


def test_kept_workers_start_at_once_and_each_runs_prepare(tmp_path, monkeypatch):
    """``start`` spawns the kept workers before any task, one per core at most (the
    caller may not have checked its memory yet), each running ``prepare`` as it starts
    (the report's sections, for reproduce); a prepare that fails is only a lost head
    start, and without a kept pool nothing starts."""
    from kinetrack.studies import executors
    from kinetrack.studies.executors import LocalExecutor

    monkeypatch.setenv("KINETRACK_TEST_PREPARED", str(tmp_path))
    single = LocalExecutor(1, keep_alive=True, prepare=f"{__name__}:_mark_prepared")
    single.start()
    assert single._live is None  # no pool: its one worker is this process
    monkeypatch.setattr(executors, "default_workers", lambda: 2)  # two cores, on any machine
    with LocalExecutor(4, keep_alive=True, prepare=f"{__name__}:_mark_prepared") as executor:
        executor.start()
        pids = {p.pid for p in executor.process_pool()._processes.values()}
        assert len(pids) == 2  # one per core, with no task of their own yet
        deadline = time.monotonic() + 120
        while len(list(tmp_path.iterdir())) < len(pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert {int(p.name) for p in tmp_path.iterdir()} == pids
    with LocalExecutor(2, keep_alive=True, prepare=f"{__name__}:_fail_to_prepare") as executor:
        executor.start()
        assert executor.process_pool().submit(os.getpid).result(timeout=120) != os.getpid()
    with LocalExecutor(2, keep_alive=True, prepare=REPORT_WORKER) as executor:
        executor.start()
        pool = executor.process_pool()
        assert all(pool.submit(_sections_loaded).result(timeout=120) for _ in range(2))


def _load_in_worker() -> tuple[bool, bool]:
    import gc

    from kinetrack.report.jobs import load_sections

    load_sections()
    return gc.isenabled(), gc.get_freeze_count() > 0


def test_a_worker_loads_the_sections_with_the_collector_paused_and_back_on():
    """In a worker, the collector is paused while the sections load, then on again, with
    what they made frozen; in this process load_sections freezes nothing."""
    import gc
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from kinetrack.report.jobs import load_sections

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(_load_in_worker).result(timeout=120) == (True, True)
    frozen = gc.get_freeze_count()
    load_sections()
    assert gc.isenabled() and gc.get_freeze_count() == frozen


def _note_the_collector() -> None:
    import gc
    from pathlib import Path

    (Path(os.environ["KINETRACK_TEST_PREPARED"]) / "collector").write_text(str(gc.isenabled()))


def _collector_state() -> tuple[bool, bool]:
    import gc

    return gc.isenabled(), gc.get_freeze_count() > 0


def test_a_kept_worker_prepares_with_the_collector_paused_and_back_on(tmp_path, monkeypatch):
    """``prepare`` runs with the collector paused; the worker's tasks find it on again,
    with what prepare loaded frozen."""
    from kinetrack.studies.executors import LocalExecutor

    monkeypatch.setenv("KINETRACK_TEST_PREPARED", str(tmp_path))
    with LocalExecutor(2, keep_alive=True, prepare=f"{__name__}:_note_the_collector") as executor:
        state = executor.process_pool().submit(_collector_state).result(timeout=120)
    assert (tmp_path / "collector").read_text() == "False"
    assert state == (True, True)


def test_the_sections_load_without_the_engine():
    """A report worker that runs no study (``reproduce`` on a complete store) loads
    neither numba nor the engine: the analyses read the metrics' names alone."""
    code = (
        "import sys\nfrom kinetrack.report.jobs import load_sections\nload_sections()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'numba' "
        "or m.startswith(('kinetrack.engine', 'kinetrack.metrics', 'kinetrack.models'))))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
