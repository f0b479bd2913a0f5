"""Executors: where a study's tasks run. Pools are created here, on use, never at import.

An executor maps a picklable function over tasks and yields results as they finish, in
any order; the runner makes the final table independent of that order. At most
``in_flight`` tasks are outstanding at once, so memory stays flat for any study size.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from kinetrack.config import ConfigError, require_count

EXECUTORS = ("local", "dask")


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalExecutor:
    """Local worker processes (``spawn``ed, so safe with numba and threads)."""

    def __init__(self, workers: int | None = None) -> None:
        require_count("workers", workers)
        self.workers = workers or default_workers()

    def describe(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def map_unordered(self, func: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        tasks = iter(tasks)
        if self.workers == 1:
            for task in tasks:
                yield func(task)
            return
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(self.workers, mp_context=context) as pool:
            pending = set()
            in_flight = 4 * self.workers
            for task in tasks:
                pending.add(pool.submit(func, task))
                if len(pending) >= in_flight:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        yield future.result()
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()


class DaskExecutor:
    """Dask distributed: a scheduler at ``scheduler`` (``tcp://HOST:PORT``), or a
    LocalCluster of ``workers`` processes started here when no address is given.

    Tasks are retried when a worker dies or fails (``retries``), so a killed worker
    costs time, never runs.
    """

    def __init__(
        self, scheduler: str | None = None, workers: int | None = None, retries: int = 3
    ) -> None:
        require_count("workers", workers)
        self.scheduler = scheduler
        self.workers = workers
        self.retries = retries

    def describe(self) -> str:
        return f"dask, scheduler {self.scheduler}" if self.scheduler else "dask, LocalCluster"

    def _client(self):
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                return Client(self.scheduler, timeout="10s"), None
            except OSError as exc:
                raise ConfigError(
                    f"scheduler {self.scheduler!r} cannot be reached ({exc})"
                ) from None
        cluster = LocalCluster(
            n_workers=self.workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        return Client(cluster), cluster

    def map_unordered(self, func: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        client, cluster = self._client()
        try:
            n_workers = max(1, len(client.scheduler_info().get("workers", {})))
            in_flight = 4 * n_workers
            tasks = iter(tasks)
            queue = as_completed()
            for task in tasks:
                queue.add(client.submit(func, task, pure=False, retries=self.retries))
                if queue.count() >= in_flight:
                    break
            for future in queue:
                yield future.result()
                future.release()
                nxt = next(tasks, None)
                if nxt is not None:
                    queue.add(client.submit(func, nxt, pure=False, retries=self.retries))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def make_executor(
    kind: str = "local", workers: int | None = None, scheduler: str | None = None
) -> LocalExecutor | DaskExecutor:
    """Build the executor named ``kind`` (``local`` or ``dask``)."""
    if kind == "local":
        if scheduler:
            raise ConfigError("scheduler needs executor 'dask' (got executor 'local')")
        return LocalExecutor(workers)
    if kind == "dask":
        return DaskExecutor(scheduler, workers)
    raise ConfigError(f"executor must be one of 'local', 'dask' (got {kind!r})")
