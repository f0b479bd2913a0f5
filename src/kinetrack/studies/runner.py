"""Run a study into a store: split into tasks, execute anywhere, record, resume.

Data flow: study -> conditions -> tasks (one condition's pending runs) -> executor ->
run records -> :class:`~kinetrack.studies.store.ResultStore`. Each run's numbers depend only
on its scenario and seed key, so the table is the same for any executor, any number of
workers, any order and any interruption.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import pandas as pd

from kinetrack.config import require_count
from kinetrack.studies.catalog import get_study
from kinetrack.studies.executors import DaskExecutor, LocalExecutor, make_executor
from kinetrack.studies.spec import Study
from kinetrack.studies.store import ResultStore, load_results
from kinetrack.studies.tasks import Task, run_id, run_task

NS_PER_ROBOT_STEP = 110.0  # cost model for time estimates (see benchmarks/)
RUNS_PER_TASK = 40


def plan_tasks(study: Study, done: set[str]) -> list[Task]:
    """Tasks for every run of ``study`` not in ``done`` (at most ``RUNS_PER_TASK`` runs
    of one condition each), costliest first; the order never changes any number."""
    tasks = []
    for cond in study.expand():
        pending = [
            (p, r)
            for r in range(study.replicates)
            for p in study.protocols
            if run_id(cond.index, p, r) not in done
        ]
        for start in range(0, len(pending), RUNS_PER_TASK):
            chunk = tuple(pending[start : start + RUNS_PER_TASK])
            tasks.append(Task(study.name, study.seed, cond.index, cond.group, cond.scenario, chunk))
    # Costliest first, so the last tasks are short and no worker idles at the end.
    tasks.sort(key=lambda t: -t.scenario.n_robots * t.scenario.n_steps * len(t.runs))
    return tasks


def estimate_seconds(study: Study, workers: int = 1) -> float:
    """Rough wall time [s] of a study from the engine's cost per robot-step."""
    robot_steps = sum(c.scenario.n_robots * c.scenario.n_steps for c in study.expand())
    runs_per_condition = len(study.protocols) * study.replicates
    return robot_steps * runs_per_condition * NS_PER_ROBOT_STEP * 1e-9 / max(1, workers)


class ProgressReporter:
    """Runs done of total, rate and ETA: a live bar on a terminal, plain lines otherwise."""

    def __init__(
        self,
        total: int,
        done: int,
        label: str,
        enabled: bool = True,
        stream=None,
        every_seconds: float = 5.0,
    ) -> None:
        self.total = total
        self.done = done
        self.start_done = done
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.every = every_seconds
        self.started = time.monotonic()
        self.last_line = 0.0
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"),
                TimeRemainingColumn(),
            )
            self.bar.start()
            self.task = self.bar.add_task(label, total=total, completed=done, rate="")

    def rate(self) -> float:
        elapsed = time.monotonic() - self.started
        return (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0

    def advance(self, count: int) -> None:
        self.done += count
        if not self.enabled:
            return
        rate = self.rate()
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, rate=f"{rate:.1f} runs/s")
            return
        now = time.monotonic()
        if now - self.last_line >= self.every or self.done == self.total:
            self.last_line = now
            left = (self.total - self.done) / rate if rate > 0 else math.nan
            eta = f"{left:.0f} s" if math.isfinite(left) else "?"
            print(
                f"[{self.label}] {self.done}/{self.total} runs "
                f"({100 * self.done / max(1, self.total):.1f}%), {rate:.1f} runs/s, ETA {eta}",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def resolve_study(study: Study | str | Path, replicates: int | None = None) -> Study:
    """A Study from an object, a bundled name or a file, with an optional replicate count."""
    if not isinstance(study, Study):
        study = get_study(study)
    require_count("replicates", replicates)
    return study.with_replicates(replicates)


def run_study(
    study: Study | str | Path,
    out: str | Path,
    executor: str | LocalExecutor | DaskExecutor = "local",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    replicates: int | None = None,
    progress: bool = True,
    batch_size: int = 500,
    flush_seconds: float = 10.0,
) -> pd.DataFrame:
    """Run every pending run of ``study`` into the store ``out`` and return the table.

    Parameters
    ----------
    study : a Study, a bundled study name or a study file
    out : store directory; running again into it resumes (done runs are skipped)
    executor : ``"local"`` (processes), ``"dask"``, or an executor object
    workers : processes (local) or LocalCluster workers (dask); default all cores
    scheduler : ``tcp://HOST:PORT`` of a running Dask scheduler
    replicates : override the study's replicate count
    progress : report progress on stderr
    batch_size, flush_seconds : write a part after this many runs or seconds

    Returns
    -------
    DataFrame of every run (see :func:`~kinetrack.studies.store.load_results`)
    """
    study = resolve_study(study, replicates)
    if isinstance(executor, str):
        executor = make_executor(executor, workers, scheduler)
    store = ResultStore(out)
    done = store.open(study)
    try:
        tasks = plan_tasks(study, done)
        reporter = ProgressReporter(study.n_runs, len(done), study.name, progress)
        buffer: list[dict[str, Any]] = []
        last_flush = time.monotonic()
        try:
            for records in executor.map_unordered(run_task, tasks):
                fresh = [r for r in records if r["run_id"] not in done]
                done.update(r["run_id"] for r in fresh)
                buffer += fresh
                reporter.advance(len(fresh))
                if len(buffer) >= batch_size or time.monotonic() - last_flush >= flush_seconds:
                    store.write_batch(buffer)
                    buffer = []
                    last_flush = time.monotonic()
        finally:
            store.write_batch(buffer)  # keep what finished, even on interruption
            reporter.close()
        return store.finalize()
    finally:
        store.close()


__all__ = ["estimate_seconds", "load_results", "plan_tasks", "run_study", "run_task"]
