"""Running a report's jobs (:mod:`kinetrack.report.jobs`): in worker processes, each as
soon as its studies are complete, or in this process one after another.

``reproduce`` hands each study's table over (:meth:`ReportJobs.add`) as soon as its store
is complete, so the analyses and figures of one study are made while the next one
simulates; :meth:`ReportJobs.finish` waits for the rest and puts the report together in
the plan's order. The workers are spawned (clean processes, started by pipes alone: no
socket file outside the report) by :class:`ReportJobs` itself, on entry, never at import;
with one core, or ``workers = 0``, the jobs run here.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Collection
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd

from kinetrack.analysis.options import AnalysisOptions
from kinetrack.report.jobs import Fragment, Job, JobInputs, load_sections, report_plan, run_job
from kinetrack.studies.executors import terminate_pool


class ReportJobs:
    """The jobs of a report of the studies ``names`` into the directory ``out``.

    ``contacts``: the studies with a contact log; ``partial``: incomplete studies (name ->
    description); ``mark``: the text on every figure of a quick report; ``workers``: how
    many processes run the jobs (default: the machine's cores; 0 runs them here, in order,
    at :meth:`finish`).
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
        self._pool: ProcessPoolExecutor | None = None
        self._started: list[str] = []

    @property
    def started(self) -> list[str]:
        """The keys of the jobs handed to the workers so far, in the order they were."""
        return list(self._started)

    def __enter__(self) -> ReportJobs:
        if self.workers:
            context = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=load_sections
            )
            for _ in range(self.workers):  # start every worker now: each loads the sections
                self._pool.submit(load_sections)
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            if exc[0] is None:
                self._pool.shutdown(wait=True)
            else:  # interrupted or failed: stop the jobs now, not after them
                terminate_pool(self._pool)
            self._pool = None

    def add(self, name: str, table: pd.DataFrame, contacts: pd.DataFrame | None = None) -> None:
        """The run table of study ``name`` (and its contact log) is complete: start
        every job that now has what it needs."""
        self._tables[name] = table
        if contacts is not None:
            self._contacts[name] = contacts
        if self._pool is not None:
            self._collect(block=False)
            self._start_ready()

    def finish(self) -> list[Fragment]:
        """Wait for every job (running those not started); return their fragments in the
        plan's order. The first failure in that order is raised."""
        missing = [s for job in self.plan for s in job.studies if s not in self._tables]
        if missing:
            raise ValueError(f"no run table was added for study {missing[0]!r}")
        if self._pool is None:
            for job in self.plan:
                self._done[job.key] = run_job(job, self._inputs(job), self.out, self.mark)
        else:
            self._start_ready()
            while self._running:
                self._collect(block=True)
                self._start_ready()
        for job in self.plan:
            if job.key in self._failed:
                raise self._failed[job.key]
        return [self._done[job.key] for job in self.plan]

    def _inputs(self, job: Job) -> JobInputs:
        values = {key: self._done[key].value for key in job.needs}
        return JobInputs(
            tables={name: self._tables[name] for name in job.studies},
            contacts={name: self._contacts[name] for name in job.contacts},
            options=self.options,
            partial={n: t for n, t in self.partial.items() if n in job.studies},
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

    def _start_ready(self) -> None:
        for job in self.plan:
            if not self._ready(job):
                continue
            try:
                future = self._pool.submit(run_job, job, self._inputs(job), self.out, self.mark)
            except BrokenProcessPool:  # the workers are gone: run it here
                self._run_here(job)
                continue
            self._running[job.key] = future
            self._started.append(job.key)

    def _collect(self, block: bool) -> None:
        """Take the finished jobs' fragments (waiting for one first, if ``block``)."""
        if block:
            wait(self._running.values(), return_when=FIRST_COMPLETED)
        for key, future in list(self._running.items()):
            if not future.done():
                continue
            del self._running[key]
            try:
                self._done[key] = future.result()
            except BrokenProcessPool:
                # a worker died (a script that starts a report at import, without ``if
                # __name__ == "__main__"``, breaks a spawned process's start): here instead
                self._run_here(next(job for job in self.plan if job.key == key))
            except Exception as exc:  # noqa: BLE001 (raised by finish, in the plan's order)
                self._failed[key] = exc

    def _run_here(self, job: Job) -> None:
        try:
            self._done[job.key] = run_job(job, self._inputs(job), self.out, self.mark)
        except Exception as exc:  # noqa: BLE001 (raised by finish, in the plan's order)
            self._failed[job.key] = exc
