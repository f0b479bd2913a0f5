"""Run a study into a store: split into tasks, execute anywhere, record, resume.

Data flow: study -> conditions -> tasks (one condition's pending runs) -> executor ->
run records -> :class:`~kinetrack.studies.store.ResultStore`. Each run's numbers depend only
on its scenario and seed key, so the table is the same for any executor, any number of
workers, any order and any interruption.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from kinetrack.config import ConfigError, require_count
from kinetrack.engine.plan import NS_PER_ROBOT_STEP, priors_alongside, run_bytes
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
    return _costliest_first(tasks, study.n_conditions)


def _costliest_first(tasks: Iterator[Task], n_conditions: int) -> Iterator[Task]:
    if n_conditions > SORT_LIMIT:
        return tasks
    return iter(
        sorted(tasks, key=lambda t: -t.scenario.n_robots * t.scenario.n_steps * len(t.runs))
    )


def plan_shared_tasks(studies: Sequence[Study], dones: Sequence[set[str]]) -> Iterator[Task]:
    """Tasks for every run of ``studies`` not in its ``dones``: :func:`plan_tasks`, except
    that runs of studies that differ only in their robots' prior (the same seed, runs and
    conditions otherwise, as :func:`~kinetrack.studies.catalog.reading_variant` makes
    them) come from one simulation, measured under each of those priors
    (:func:`~kinetrack.metrics.measure_priors`). Each record is exactly the one its own
    study's task would give."""
    if len(studies) == 1 or not _same_runs(studies):
        return itertools.chain(*(plan_tasks(s, d) for s, d in zip(studies, dones, strict=True)))
    first = studies[0]
    tasks = (
        task
        for conds in zip(*(s.iter_conditions() for s in studies), strict=True)
        for task in _shared_condition_tasks(studies, conds, dones)
    )
    return _costliest_first(tasks, first.n_conditions)


def _same_runs(studies: Sequence[Study]) -> bool:
    """Whether ``studies`` have the same seed, runs and conditions, and no contact logs."""
    first = studies[0]
    keys = ("seed", "replicates", "protocols", "common_seeds", "n_conditions")
    return all(
        not study.contacts and all(getattr(study, k) == getattr(first, k) for k in keys)
        for study in studies
    )


def _shared_condition_tasks(studies, conds, dones) -> Iterator[Task]:
    """One condition's tasks (``conds``: that condition of each study): shared where its
    scenarios differ only in the prior and a run may be measured under each
    (:func:`~kinetrack.engine.plan.priors_alongside`), else each study's own."""
    host = conds[0].scenario.replace(prior="uninformed")
    priors = [cond.scenario.prior for cond in conds]
    shareable = (
        priors_alongside(host) is None
        and len(set(priors)) == len(priors)
        and all(
            cond.scenario == host.replace(prior=cond.scenario.prior)
            and (cond.group, cond.seed_condition) == (conds[0].group, conds[0].seed_condition)
            for cond in conds
        )
    )
    if not shareable:
        for study, cond, done in zip(studies, conds, dones, strict=True):
            yield from _condition_tasks(study, cond, done)
        return
    first, cond = studies[0], conds[0]
    wanting: dict[tuple[int, ...], list[tuple[str, int]]] = {}  # studies -> their runs
    for r in range(first.replicates):
        for p in first.protocols:
            key = run_id(cond.index, p, r)
            who = tuple(j for j, done in enumerate(dones) if key not in done)
            if who:
                wanting.setdefault(who, []).append((p, r))
    for who, pending in wanting.items():
        readings = tuple((studies[j].name, priors[j]) for j in who)
        for start in range(0, len(pending), RUNS_PER_TASK):
            yield Task(
                first.name,
                first.seed,
                cond.index,
                cond.group,
                host,
                tuple(pending[start : start + RUNS_PER_TASK]),
                False,
                cond.seed_condition if first.common_seeds else None,
                readings,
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
    return _run_stores([study], [Path(out)], executor, progress, batch_size, flush_seconds)[0]


def run_studies(
    studies: Sequence[Study | str | Path],
    outs: Sequence[str | Path],
    executor: str | LocalExecutor | DaskExecutor = "local",
    *,
    workers: int | None = None,
    progress: bool = True,
    batch_size: int = 500,
    flush_seconds: float = 10.0,
) -> list[pd.DataFrame]:
    """:func:`run_study` of each of ``studies`` into its store in ``outs``, at once: one
    queue of tasks, and runs of studies that differ only in their robots' prior (such as
    the paper's factorial and its ``briefed`` and ``uniform`` readings) taken from one
    simulation each (:func:`plan_shared_tasks`). Every table is the one :func:`run_study`
    gives; an interrupted call resumes each store.

    Examples
    --------
    >>> from kinetrack.studies import make_study, run_studies, run_study
    >>> spec = {"name": "tiny", "seed": 1, "replicates": 2, "base": {"duration": 20.0},
    ...         "grid": {"n_robots": [10, 40]}}
    >>> briefed = {**spec, "name": "tiny-briefed", "base": {**spec["base"], "prior": "briefed"}}
    >>> tables = run_studies([make_study(spec), make_study(briefed)],
    ...                      ["runs/both/tiny", "runs/both/tiny-briefed"], workers=1,
    ...                      progress=False)
    >>> alone = run_study(make_study(briefed), "runs/alone", workers=1, progress=False)
    >>> tables[1].drop(columns="kinetrack_version").equals(alone.drop(columns="kinetrack_version"))
    True
    """
    studies = [resolve_study(study) for study in studies]
    outs = [Path(out) for out in outs]
    if not studies and not outs:
        return []
    if len(outs) != len(studies):
        raise ConfigError(
            f"outs must name one store per study (got {len(outs)} for {len(studies)})"
        )
    names = [study.name for study in studies]
    if len(set(names)) < len(names) or len(set(outs)) < len(outs):
        raise ConfigError("studies must have different names and stores (got repeats)")
    if isinstance(executor, str):
        executor = make_executor(executor, workers, scratch=outs[0])
    return _run_stores(studies, outs, executor, progress, batch_size, flush_seconds)


def _run_stores(
    studies: list[Study],
    outs: list[Path],
    executor: LocalExecutor | DaskExecutor,
    progress: bool,
    batch_size: int,
    flush_seconds: float,
) -> list[pd.DataFrame]:
    """Run every pending run of ``studies`` into the stores ``outs`` and return their
    tables (:func:`run_study`, :func:`run_studies`)."""
    for study in studies:
        check_study_memory(study, getattr(executor, "workers", None) or 1)
    stores = [ResultStore(out) for out in outs]
    where = {study.name: index for index, study in enumerate(studies)}
    total = sum(study.n_runs for study in studies)
    label = " + ".join(where)
    with stop_signals(), contextlib.ExitStack() as opened:
        dones = []
        for study, store in zip(studies, stores, strict=True):
            dones.append(store.open(study))
            opened.callback(store.close)
            if store.quarantined:
                names = ", ".join(p.name for p in store.quarantined)
                print(
                    f"[{study.name}] {len(store.quarantined)} unreadable part file(s) moved to "
                    f"{store.quarantined[0].parent}: {names}; their runs are computed again",
                    file=sys.stderr,
                    flush=True,
                )
        tasks = plan_shared_tasks(studies, dones)
        reporter = ProgressReporter(total, sum(map(len, dones)), label, progress)
        buffers: list[list[dict[str, Any]]] = [[] for _ in studies]
        last_flush = time.monotonic()

        def take(records: list[dict[str, Any]]) -> None:
            fresh = 0
            for record in records:
                index = where[record["study"]]
                if record["run_id"] not in dones[index]:
                    dones[index].add(record["run_id"])
                    buffers[index].append(record)
                    fresh += 1
            reporter.advance(fresh)

        def flush() -> None:
            for store, buffer in zip(stores, buffers, strict=True):
                store.write_batch(buffer)
                buffer.clear()

        results = executor.map_unordered(run_task, tasks)
        try:
            for records in results:
                take(records)
                waiting = sum(map(len, buffers))
                if waiting >= batch_size or time.monotonic() - last_flush >= flush_seconds:
                    flush()
                    last_flush = time.monotonic()
        except StudyStopped as stop:
            with ignored_signals():
                results.close()  # stops the workers, keeps runs that had finished
                for records in getattr(executor, "leftovers", []):
                    take(records)
                flush()
                reporter.close()
            stop.saved, stop.total = sum(map(len, dones)), total
            stop.directory = outs[0] if len(outs) == 1 else Path(os.path.commonpath(outs))
            raise
        finally:
            with ignored_signals():
                results.close()
                flush()  # keep what finished, even on an error
                reporter.close()
        return [store.finalize() for store in stores]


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
    "plan_shared_tasks",
    "plan_tasks",
    "run_studies",
    "run_study",
    "run_task",
]
