"""Running a report's jobs (:mod:`kinetrack.report.jobs`): in worker processes, each as
soon as its studies are complete, or in this process one after another.

``reproduce`` hands each study's table over (:meth:`ReportJobs.add`) as soon as its store
is complete, so the analyses and figures of one study are made while the next one
simulates; :meth:`ReportJobs.finish` waits for the rest and puts the report together in
the plan's order. A thread of this process hands the jobs out, one per idle worker, the
earliest in the plan first among those that have what they need (so a job that waited
for another's value does not queue behind later ones). The workers are spawned (clean
processes, started by pipes alone: no socket file outside the report) by
:class:`ReportJobs` itself, on entry, never at import; with one core, or ``workers = 0``,
the jobs run here, in the plan's order, at :meth:`~ReportJobs.finish`.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Collection
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd

from kinetrack.analysis.options import AnalysisOptions
from kinetrack.report.jobs import (
    Fragment,
    Job,
    JobInputs,
    load_sections,
    report_plan,
    run_job,
    worker_init,
)
from kinetrack.studies.executors import terminate_pool


class ReportJobs:
    """The jobs of a report of the studies ``names`` into the directory ``out``.

    ``contacts``: the studies with a contact log; ``partial``: incomplete studies (name ->
    description); ``mark``: the text on every figure of a quick
    report; ``workers``: how many processes run the jobs (default: the machine's cores;
    0 runs them here, in order, at :meth:`finish`); ``pool``: worker processes to share
    (a pipeline's, :meth:`~kinetrack.studies.executors.LocalExecutor.process_pool`: its
    studies' workers then make the report too, and no others start), else the jobs get
    processes of their own.
    """

    def __init__(
        self,
        out: Path,
        names: Collection[str],
        *,
        contacts: Collection[str] = (),
        options: AnalysisOptions | None = None,
        partial: dict[str, str] | None = None,
        mark: str | None = None,
        workers: int | None = None,
        pool: ProcessPoolExecutor | None = None,
    ) -> None:
        self.out = Path(out)
        self.plan: list[Job] = report_plan(names, contacts)
        self.options = options or AnalysisOptions()
        self.partial = dict(partial or {})
        self.mark = mark
        count = (os.cpu_count() or 1) if workers is None else workers
        self.workers = min(count, len(self.plan)) if count > 1 else 0
        self._tables: dict[str, pd.DataFrame] = {}
        self._contacts: dict[str, pd.DataFrame] = {}
        self._running: dict[str, Future] = {}
        self._done: dict[str, Fragment] = {}
        self._failed: dict[str, BaseException] = {}
        self._started: list[tuple[str, tuple[str, ...]]] = []
        self._pool: ProcessPoolExecutor | None = None
        self._shared = pool
        self._changed = threading.Condition()  # a table came, a job ended, or finish
        self._finishing = False
        self._cancelled = False
        self._broken = False  # the workers are gone: what is left runs here
        self._dispatcher: threading.Thread | None = None

    @property
    def started(self) -> list[tuple[str, tuple[str, ...]]]:
        """The jobs handed to the workers so far, in the order they were: each job's key
        and the studies whose tables had been added then."""
        with self._changed:
            return list(self._started)

    def __enter__(self) -> ReportJobs:
        if self.workers and self._shared is not None:
            self._pool = self._shared
        elif self.workers:
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=worker_init
            )
        if self._pool is not None:
            for _ in range(self.workers):  # start every worker now: each loads the sections
                self._pool.submit(load_sections)
            self._dispatcher = threading.Thread(
                target=self._dispatch, name="kinetrack-report-jobs", daemon=True
            )
            self._dispatcher.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop_dispatcher(cancel=exc[0] is not None)
        if self._pool is self._shared:  # its owner stops it
            self._pool = None
        if self._pool is not None:
            if exc[0] is None:
                self._pool.shutdown(wait=True)
            else:  # interrupted or failed: stop the jobs now, not after them
                terminate_pool(self._pool)
            self._pool = None

    def add(self, name: str, table: pd.DataFrame, contacts: pd.DataFrame | None = None) -> None:
        """The run table of study ``name`` (and its contact log) is here: the jobs that
        now have what they need may start."""
        with self._changed:
            self._tables[name] = table
            if contacts is not None:
                self._contacts[name] = contacts
            self._changed.notify_all()

    def finish(self) -> list[Fragment]:
        """Wait for every job (running here those the workers could not); return their
        fragments in the plan's order. The first failure in that order is raised."""
        missing = [s for job in self.plan for s in job.studies if s not in self._tables]
        if missing:
            raise ValueError(f"no run table was added for study {missing[0]!r}")
        self._stop_dispatcher()
        for job in self.plan:  # every job, here, without workers or after they broke
            if job.key not in self._done and job.key not in self._failed:
                self._run_here(job)
            if job.key in self._failed:
                raise self._failed[job.key]
        return [self._done[job.key] for job in self.plan]

    # ---- the dispatcher thread ---------------------------------------------------------
    def _stop_dispatcher(self, cancel: bool = False) -> None:
        """Let the dispatcher hand out what is left and wait for every running job (with
        ``cancel``: stop handing out, at once)."""
        if self._dispatcher is None:
            return
        with self._changed:
            self._finishing = True
            self._cancelled |= cancel
            self._changed.notify_all()
        self._dispatcher.join()
        self._dispatcher = None

    def _dispatch(self) -> None:
        while True:
            with self._changed:
                if self._cancelled:
                    return
                self._take_finished()
                chosen = [] if self._broken else self._choose()
                if not chosen:
                    if (
                        self._finishing
                        and not self._running
                        and (self._broken or not self._startable())
                    ):
                        return
                    self._changed.wait()
                    continue
            for job, inputs in chosen:  # outside the lock: a callback may want it
                self._submit(job, inputs)

    def _inputs(self, job: Job) -> JobInputs:
        values = {key: self._done[key].value for key in job.needs}
        return JobInputs(
            tables={name: self._tables[name] for name in job.studies},
            contacts={name: self._contacts[name] for name in job.contacts},
            options=self.options,
            partial=dict(self.partial),
            values=values,
        )

    def _ready(self, job: Job) -> bool:
        return (
            job.key not in self._running
            and job.key not in self._done
            and job.key not in self._failed
            and all(name in self._tables for name in job.studies)
            and all(name in self._contacts for name in job.contacts)
            and all(key in self._done for key in job.needs)
        )

    def _startable(self) -> bool:
        return any(self._ready(job) for job in self.plan)

    def _choose(self) -> list[tuple[Job, JobInputs]]:
        """The earliest ready jobs of the plan, one per idle worker, marked running."""
        chosen = []
        for job in self.plan:
            if len(self._running) >= self.workers:
                break
            if self._ready(job):
                chosen.append((job, self._inputs(job)))
                self._running[job.key] = None  # its future comes with the submission
                self._started.append((job.key, tuple(self._tables)))
        return chosen

    def _submit(self, job: Job, inputs: JobInputs) -> None:
        try:
            future = self._pool.submit(run_job, job, inputs, self.out, self.mark)
        except (BrokenProcessPool, RuntimeError):  # broken, or stopped by its owner
            with self._changed:
                del self._running[job.key]
                self._broken = True
            return
        with self._changed:
            self._running[job.key] = future
        future.add_done_callback(self._wake)

    def _wake(self, _future: Future) -> None:
        with self._changed:
            self._changed.notify_all()

    def _take_finished(self) -> None:
        for key, future in list(self._running.items()):
            if future is None or not future.done():
                continue
            del self._running[key]
            try:
                self._done[key] = future.result()
            except BrokenProcessPool:
                # a worker died (a script that starts a report at import, without ``if
                # __name__ == "__main__"``, breaks a spawned process's start): finish
                # runs what is left here
                self._broken = True
            except Exception as exc:  # noqa: BLE001 (raised by finish, in the plan's order)
                self._failed[key] = exc

    def _run_here(self, job: Job) -> None:
        if any(need in self._failed for need in job.needs):
            return  # finish raises the failure of the job it needed first
        try:
            self._done[job.key] = run_job(job, self._inputs(job), self.out, self.mark)
        except Exception as exc:  # noqa: BLE001 (raised by finish, in the plan's order)
            self._failed[job.key] = exc
