"""Executors: where a study's tasks run. Pools are created here, on use, never at import.

An executor maps a picklable function over tasks and yields results as they finish, in
any order; the runner makes the final table independent of that order. At most
``in_flight`` tasks are outstanding at once, so memory stays flat for any study size.
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import multiprocessing
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from kinetrack.config import ConfigError, require_count
from kinetrack.outputs import TEMP_PREFIX, refuse_link


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class LocalExecutor:
    """Local worker processes (``spawn``ed, so safe with numba and threads, and started
    by pipes alone: a fork server would listen on a socket file outside the output
    folder; docs/develop.md, "The life of a report").

    With ``keep_alive``, the worker processes outlive one :meth:`map_unordered` and serve
    the next (a pipeline running many studies starts them once; starting a pool costs
    about a second); :meth:`close`, or leaving a ``with`` block, stops them.
    ``prepare``: a function (``"module:function"``, imported in the worker only) each
    worker runs as it starts, such as loading what its later work imports.
    """

    def __init__(
        self,
        workers: int | None = None,
        retries: int = 3,
        keep_alive: bool = False,
        prepare: str | None = None,
    ) -> None:
        require_count("workers", workers)
        self.workers = workers or default_workers()
        self.retries = retries
        self.keep_alive = keep_alive
        self.prepare = prepare
        self._live: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close(now=exc[0] is not None)

    def close(self, now: bool = False) -> None:
        """Stop the kept worker processes, if any: after their current work, or ``now``
        (leaving a ``with`` block on an exception: Ctrl-C during a report's jobs)."""
        if self._live is not None:
            if now:
                terminate_pool(self._live)
            else:
                self._live.shutdown(wait=True)
            self._live = None

    def describe(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def process_pool(self) -> ProcessPoolExecutor | None:
        """The kept worker processes (started now if need be), for a pipeline's other work
        between and beside its studies (the report's jobs); None when tasks run in this
        process (one worker) or the pool is not kept. A pool that breaks is replaced for
        the studies only: work handed to the old one fails with ``BrokenProcessPool``."""
        if self.workers == 1 or not self.keep_alive:
            return None
        return self._pool()

    def start(self) -> None:
        """Start the kept worker processes now, not with the first task, so that each
        imports (for about a second, and runs ``prepare``) while this process goes on:
        one per core at most, since a caller may not have checked yet that its work fits
        (the rest start with the tasks). Nothing happens with one worker or a pool that
        is not kept."""
        pool = self.process_pool()
        if pool is not None:
            for _ in range(min(self.workers, default_workers())):  # one more each
                pool.submit(os.getpid)

    def map_unordered(self, func: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        """Results of ``func`` over ``tasks`` as they finish.

        A worker process that dies (killed, out of memory) breaks the pool: a new pool is
        started and the tasks that were lost are submitted again, up to ``retries`` times
        each. If the caller stops early (an exception, a signal, closing the generator),
        queued tasks are cancelled and the worker processes are terminated at once;
        results that had finished but were not yet taken are kept in :attr:`leftovers`.
        """
        self.leftovers: list[Any] = []
        tasks = iter(tasks)
        if self.workers == 1:
            for task in tasks:
                yield func(task)
            return
        pool = self._pool()
        pending: dict = {}  # future -> task
        ready: list = []  # finished futures not yet handed to the caller
        tries: dict[int, int] = {}
        try:
            in_flight = 4 * self.workers
            while True:
                while len(pending) < in_flight:
                    task = next(tasks, None)
                    if task is None:
                        break
                    pending[pool.submit(func, task)] = task
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                lost = []
                for future in done:
                    task = pending.pop(future)
                    if isinstance(future.exception(), BrokenProcessPool):
                        lost.append(task)
                    else:
                        ready.append(future)
                while ready:
                    yield ready.pop().result()
                if lost:  # a worker died: every queued task of that pool is lost with it
                    lost += list(pending.values())
                    pending.clear()
                    self._live = None
                    terminate_pool(pool)
                    pool = self._pool()
                    for task in lost:
                        tries[id(task)] = tries.get(id(task), 0) + 1
                        if tries[id(task)] > self.retries:
                            raise ConfigError(
                                f"a worker process died {self.retries} times running the same "
                                "task (out of memory?); finished runs are saved"
                            )
                        pending[pool.submit(func, task)] = task
        except BaseException:
            finished = ready + [f for f in pending if f.done() and not f.cancelled()]
            self.leftovers = [f.result() for f in finished if f.exception() is None]
            self._live = None
            terminate_pool(pool)
            raise
        if not self.keep_alive:
            self._live = None
            pool.shutdown(wait=True)

    def _pool(self) -> ProcessPoolExecutor:
        """The kept pool, or a new one."""
        if self._live is not None:
            return self._live
        context = multiprocessing.get_context("spawn")
        self._live = ProcessPoolExecutor(
            self.workers,
            mp_context=context,
            initializer=worker_init,
            initargs=(os.getpid(), self.prepare),
        )
        return self._live


def worker_init(parent_pid: int, prepare: str | None = None) -> None:
    """Set up a local worker process: the parent alone handles Ctrl-C, the worker exits
    within a second once its parent is gone (even after SIGKILL, which nothing can catch),
    and without the interpreter's teardown when the pool stops (:func:`skip_teardown`);
    then it runs ``prepare`` (``"module:function"``), if given."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    skip_teardown()

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="kinetrack-parent-watch", daemon=True).start()
    if prepare is not None:
        with collector_paused():
            _run_prepare(prepare)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Pause the garbage collector while a worker process loads its modules, then freeze
    what they made (kept out of every later pass). Its passes over the growing heap were
    a quarter of a report worker's start; nothing it made then is garbage."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def _run_prepare(prepare: str) -> None:
    """Run the function ``prepare`` names. Only a head start: a failure here would break
    the pool, so it is dropped, and the work that needs those imports raises it itself."""
    import importlib

    module, _, name = prepare.partition(":")
    try:
        getattr(importlib.import_module(module), name)()
    except Exception:  # noqa: BLE001 (raised again, with its context, by the work itself)
        pass


def skip_teardown() -> None:
    """End this worker process, when its pool stops, without the interpreter's teardown of
    every module (a third of a second once the analyses are loaded, which the parent
    waits for). By the time exit handlers run, multiprocessing has sent the last results
    and flushed the standard streams; registered in the worker's initializer, before any
    other, this handler runs after every other one."""
    atexit.register(os._exit, 0)


def terminate_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel queued tasks and stop the workers now, not after their current tasks."""
    # ProcessPoolExecutor has no public terminate before Python 3.14.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)


class DaskExecutor:
    """Dask distributed: a scheduler at ``scheduler`` (``tcp://HOST:PORT``), or a
    LocalCluster of ``workers`` processes started here when no address is given.

    Tasks are retried when a worker dies or fails (``retries``), so a killed worker
    costs time, never runs. A LocalCluster's workers keep their scratch space (dask's
    locks and worker folders) in a folder made for it inside ``scratch`` (the output
    folder) and removed when the cluster stops; dask's default is the system's
    temporary folder, outside what the user named. Its dashboard listens on loopback.
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        retries: int = 3,
        scratch: str | os.PathLike | None = None,
    ) -> None:
        require_count("workers", workers)
        self.scheduler = probe_scheduler(scheduler) if scheduler is not None else None
        self.workers = workers
        self.retries = retries
        self.scratch = scratch

    def describe(self) -> str:
        return f"dask, scheduler {self.scheduler}" if self.scheduler else "dask, LocalCluster"

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to stop: each map connects and disconnects on its own."""

    def _client(self):
        """A client of the scheduler, or of a LocalCluster started now: ``(client,
        cluster or None, the cluster's scratch folder or None)``."""
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                return Client(self.scheduler, timeout="10s"), None, None
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    f"scheduler {self.scheduler!r} cannot be reached ({exc})", param="scheduler"
                ) from None
        scratch = None
        if self.scratch is not None:
            refuse_link(Path(self.scratch), "directory")
            scratch = Path(tempfile.mkdtemp(prefix=f"{TEMP_PREFIX}dask-", dir=self.scratch))
        try:
            cluster = LocalCluster(
                n_workers=self.workers or default_workers(),
                threads_per_worker=1,
                processes=True,
                dashboard_address="127.0.0.1:0",  # a free port: two clusters do not clash
                local_directory=scratch,  # the workers' and nannies'
                scheduler_kwargs={"local_directory": scratch},  # and the scheduler's
            )
        except BaseException:
            _remove_scratch(scratch)
            raise
        return Client(cluster), cluster, scratch

    def map_unordered(self, func: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        client, cluster, scratch = self._client()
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
                _remove_scratch(scratch)


def _remove_scratch(scratch: Path | None) -> None:
    """Remove the scratch folder a LocalCluster was given (made by this process)."""
    if scratch is not None and scratch.is_dir() and not scratch.is_symlink():
        shutil.rmtree(scratch, ignore_errors=True)


PROBE_SECONDS = 5.0
SCHEDULER_SCHEMES = ("tcp", "tls")


def parse_scheduler(address: str) -> tuple[str, str, int]:
    """Split ``tcp://HOST:PORT`` (or ``HOST:PORT``) into scheme, host and port."""
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    usage = f"scheduler must be an address tcp://HOST:PORT (got {address!r})"
    if scheme in ("http", "https"):
        raise ConfigError(
            f"{usage}: that is a web address, perhaps the dashboard's; the scheduler's "
            "address is printed by 'dask scheduler' as tcp://...",
            param="scheduler",
        )
    if scheme not in SCHEDULER_SCHEMES:
        raise ConfigError(f"{usage}: scheme must be tcp or tls", param="scheduler")
    host, colon, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"{usage}: it needs a host and a port 1-65535", param="scheduler")
    return scheme, host, int(port)


def probe_scheduler(address: str, timeout: float = PROBE_SECONDS) -> str:
    """Check, within ``timeout`` seconds, that a Dask scheduler listens at ``address``.

    A Dask scheduler greets a new TCP connection with a small framed handshake (an
    8-byte length, then a message of a few hundred bytes). Anything else (a dashboard or
    another web server, which wait for a request; a service that greets with text) is
    refused with one clear message, before any work starts. Returns the address with
    its scheme.
    """
    import socket

    scheme, host, port = parse_scheduler(address)
    try:
        connection = socket.create_connection((host, port), timeout=timeout)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(
            f"scheduler {address!r} cannot be reached ({reason})", param="scheduler"
        ) from None
    with connection:
        if scheme == "tls":
            return f"{scheme}://{host}:{port}"  # the TLS client speaks first
        connection.settimeout(timeout)
        header = b""
        try:
            while len(header) < 8:
                chunk = connection.recv(8 - len(header))
                if not chunk:
                    break
                header += chunk
        except OSError:
            pass
    size = int.from_bytes(header, "little") if len(header) == 8 else 0
    if not 0 < size <= 1 << 20:
        raise ConfigError(
            f"scheduler {address!r} does not answer like a Dask scheduler (no handshake "
            f"within {timeout:g} s); is it the dashboard's port?",
            param="scheduler",
        )
    return f"{scheme}://{host}:{port}"


def make_executor(
    kind: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    keep_alive: bool = False,
    prepare: str | None = None,
    scratch: str | os.PathLike | None = None,
) -> LocalExecutor | DaskExecutor:
    """Build the executor named ``kind`` (``local`` or ``dask``); ``keep_alive`` keeps
    local workers between studies until the executor is closed, and each local worker
    runs ``prepare`` as it starts (:class:`LocalExecutor`); a dask LocalCluster keeps its
    scratch space inside ``scratch`` (:class:`DaskExecutor`)."""
    if kind == "local":
        if scheduler is not None:  # even an empty one: it was asked for and would do nothing
            raise ConfigError(
                "scheduler needs executor 'dask' (got executor 'local')", param="scheduler"
            )
        return LocalExecutor(workers, keep_alive=keep_alive, prepare=prepare)
    if kind == "dask":
        return DaskExecutor(scheduler, workers, scratch=scratch)
    raise ConfigError(f"executor must be one of 'local', 'dask' (got {kind!r})")
