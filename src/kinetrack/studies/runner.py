"""Run a study into a store: split into tasks, execute anywhere, record, resume.

Data flow: study -> conditions -> tasks (one condition's pending runs) -> executor ->
run records -> :class:`~kinetrack.studies.store.ResultStore`. Each run's numbers depend only
on its scenario and seed key, so the table is the same for any executor, any number of
workers, any order and any interruption.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from kinetrack.config import require_count
from kinetrack.engine.plan import NS_PER_ROBOT_STEP, run_bytes
from kinetrack.errors import StudyStopped
from kinetrack.memory import check_study
from kinetrack.studies.catalog import get_study
from kinetrack.studies.executors import DaskExecutor, LocalExecutor, make_executor
from kinetrack.studies.spec import Study
from kinetrack.studies.store import ResultStore, load_results
from kinetrack.studies.tasks import Task, run_id, run_task

RUNS_PER_TASK = 40


SORT_LIMIT = 20_000  # conditions up to which tasks are planned at once, costliest first


def _condition_tasks(study: Study, cond, done: set[str]) -> Iterator[Task]:
    pending = [
        (p, r)
        for r in range(study.replicates)
        for p in study.protocols
        if run_id(cond.index, p, r) not in done
    ]
    for start in range(0, len(pending), RUNS_PER_TASK):
        chunk = tuple(pending[start : start + RUNS_PER_TASK])
        yield Task(
            study.name,
            study.seed,
            cond.index,
            cond.group,
            cond.scenario,
            chunk,
            study.contacts,
            cond.seed_condition if study.common_seeds else None,
        )


def plan_tasks(study: Study, done: set[str]) -> Iterator[Task]:
    """Tasks for every run of ``study`` not in ``done`` (at most ``RUNS_PER_TASK`` runs
    of one condition each). Up to ``SORT_LIMIT`` conditions they come costliest first, so
    that no worker idles at the end; a larger study is planned lazily, in condition order.
    The order never changes any number."""
    tasks = (t for cond in study.iter_conditions() for t in _condition_tasks(study, cond, done))
    if study.n_conditions > SORT_LIMIT:
        return tasks
    return iter(
        sorted(tasks, key=lambda t: -t.scenario.n_robots * t.scenario.n_steps * len(t.runs))
    )


def estimate_seconds(study: Study, workers: int = 1) -> float:
    """Rough wall time [s] of a study from the engine's cost per robot-step."""
    runs_per_condition = len(study.protocols) * study.replicates
    return study.robot_steps() * runs_per_condition * NS_PER_ROBOT_STEP * 1e-9 / max(1, workers)


def check_study_memory(study: Study, workers: int) -> None:
    """Refuse a study whose bookkeeping or largest runs do not fit in memory."""
    shared = len(study.protocols) > 1  # a task's protocols share their draws
    largest = max(run_bytes(c.scenario, shared=shared) for c in study.check_conditions())
    check_study(study.n_runs, largest, workers)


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
        self.first_at: float | None = None
        self.first_done = done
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
        """Runs per second since the first result came back (start-up excluded: spawning
        workers and loading the compiled engine would make the first estimate far off)."""
        if self.first_at is None:
            return 0.0
        elapsed = time.monotonic() - self.first_at
        return (self.done - self.first_done) / elapsed if elapsed > 0 else 0.0

    def advance(self, count: int) -> None:
        self.done += count
        if self.first_at is None:
            self.first_at, self.first_done = time.monotonic(), self.done
        if not self.enabled:
            return
        rate = self.rate()
        if self.bar is not None:
            shown = f"{rate:.1f} runs/s" if rate > 0 else ""
            self.bar.update(self.task, completed=self.done, rate=shown)
            return
        now = time.monotonic()
        if now - self.last_line >= self.every or self.done == self.total:
            self.last_line = now
            left = (self.total - self.done) / rate if rate > 0 else math.nan
            if self.done >= self.total:
                eta = "done"
            elif math.isfinite(left):
                eta = f"ETA {left:.0f} s"
            else:
                eta = "ETA after the next results"
            speed = f"{rate:.1f} runs/s, " if rate > 0 else ""
            print(
                f"[{self.label}] {self.done}/{self.total} runs "
                f"({100 * self.done / max(1, self.total):.1f}%), {speed}{eta}",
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

    Examples
    --------
    >>> from kinetrack.studies import make_study, run_study
    >>> study = make_study({
    ...     "name": "tiny", "seed": 1, "replicates": 2, "protocols": ["none", "pairwise"],
    ...     "base": {"duration": 20.0}, "grid": {"n_robots": [10, 40]},
    ... })
    >>> table = run_study(study, out="runs/tiny", workers=1, progress=False)
    >>> len(table), sorted(set(table["protocol"]))  # 2 sizes x 2 protocols x 2 replicates
    (8, ['none', 'pairwise'])
    >>> len(run_study(study, out="runs/tiny", workers=1, progress=False))  # resumes: no rerun
    8
    """
    study = resolve_study(study, replicates)
    if isinstance(executor, str):
        executor = make_executor(executor, workers, scheduler, scratch=out)
    check_study_memory(study, getattr(executor, "workers", None) or 1)
    store = ResultStore(out)
    with stop_signals():
        done = store.open(study)
        try:
            if store.quarantined:
                names = ", ".join(p.name for p in store.quarantined)
                print(
                    f"[{study.name}] {len(store.quarantined)} unreadable part file(s) moved to "
                    f"{store.quarantined[0].parent}: {names}; their runs are computed again",
                    file=sys.stderr,
                    flush=True,
                )
            tasks = plan_tasks(study, done)
            reporter = ProgressReporter(study.n_runs, len(done), study.name, progress)
            buffer: list[dict[str, Any]] = []
            last_flush = time.monotonic()

            def take(records: list[dict[str, Any]]) -> None:
                fresh = [r for r in records if r["run_id"] not in done]
                done.update(r["run_id"] for r in fresh)
                buffer.extend(fresh)
                reporter.advance(len(fresh))

            results = executor.map_unordered(run_task, tasks)
            try:
                for records in results:
                    take(records)
                    if len(buffer) >= batch_size or time.monotonic() - last_flush >= flush_seconds:
                        store.write_batch(buffer)
                        buffer.clear()
                        last_flush = time.monotonic()
            except StudyStopped as stop:
                with ignored_signals():
                    results.close()  # stops the workers, keeps runs that had finished
                    for records in getattr(executor, "leftovers", []):
                        take(records)
                    store.write_batch(buffer)
                    buffer.clear()
                    reporter.close()
                stop.saved, stop.total, stop.directory = len(done), study.n_runs, Path(out)
                raise
            finally:
                with ignored_signals():
                    results.close()
                    store.write_batch(buffer)  # keep what finished, even on an error
                    reporter.close()
            return store.finalize()
        finally:
            store.close()


@contextmanager
def stop_signals() -> Iterator[None]:
    """Turn SIGINT and SIGTERM into :class:`StudyStopped` while a study runs, so that
    finished runs are saved, the lock released and the workers stopped. Only the main
    thread can take signals; elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise StudyStopped(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def ignored_signals() -> Iterator[None]:
    """Hold off SIGINT and SIGTERM while finished runs are being saved."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


__all__ = [
    "StudyStopped",
    "estimate_seconds",
    "load_results",
    "plan_tasks",
    "run_study",
    "run_task",
]
