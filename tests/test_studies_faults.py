"""A study survives every fault without losing a run: signals, a killed parent, damaged
parts, two processes on one store, a scheduler that is not one."""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import pandas as pd
import psutil
import pytest

from kinetrack.config import ConfigError
from kinetrack.studies.catalog import reading_variant
from kinetrack.studies.executors import probe_scheduler
from kinetrack.studies.runner import run_studies, run_study
from kinetrack.studies.spec import load_study
from kinetrack.studies.store import CORRUPT_DIR, RESULTS_FILE, ResultStore, load_results

LONG = """
name = "long"
seed = {seed}
replicates = 2
protocols = ["none", "pairwise"]
[base]
duration = 4000.0
[grid]
n_robots = [20, 40]
comm_radius = [5.0, 10.0, 15.0]
"""


@pytest.fixture(scope="module")
def long_study(tmp_path_factory, seed):
    path = tmp_path_factory.mktemp("long") / "long.toml"
    path.write_text(LONG.format(seed=seed))
    return path


@pytest.fixture(scope="module")
def long_reference(long_study, tmp_path_factory):
    out = tmp_path_factory.mktemp("long-reference") / "store"
    return run_study(long_study, out, workers=2, progress=False)


class StudyProcess:
    """``kinetrack study run`` in a child process, its stderr collected line by line."""

    def __init__(self, study, out, workers: int = 2, code: str | None = None) -> None:
        args = [str(study), "--out", str(out), "--workers", str(workers)]
        if code is None:
            code = "from kinetrack.cli import main; main()"
            args = ["study", "run", *args]
        self.proc = subprocess.Popen(
            [sys.executable, "-c", code, *args],
            stderr=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)

    def wait_for_progress(self, timeout: float = 60.0) -> None:
        """Until the first runs have come back (a progress line with runs done > 0)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.proc.poll() is None:
            if any(
                "runs (" in line and not line.split("] ")[1].startswith("0/") for line in self.lines
            ):
                return
            time.sleep(0.05)
        pytest.fail(f"no progress within {timeout} s: {''.join(self.lines)}")

    def workers(self) -> list[psutil.Process]:
        return psutil.Process(self.proc.pid).children(recursive=True)

    def finish(self, timeout: float = 30.0) -> int:
        code = self.proc.wait(timeout=timeout)
        self.reader.join(timeout=5)
        return code


def gone_within(processes: list[psutil.Process], seconds: float) -> bool:
    _, alive = psutil.wait_procs(processes, timeout=seconds)
    return not alive


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_saves_finished_runs_and_the_study_resumes(
    long_study, long_reference, tmp_path, signum
):
    out = tmp_path / "store"
    child = StudyProcess(long_study, out)
    child.wait_for_progress()
    workers = child.workers()
    assert workers, "expected worker processes"
    started = time.monotonic()
    child.proc.send_signal(signum)
    code = child.finish()
    assert time.monotonic() - started < 15, "the stop was not prompt"
    text = "".join(child.lines)
    assert code == 128 + signum, text
    assert f"stopped by {signal.Signals(signum).name}" in text and "resume" in text
    assert "Traceback" not in text
    assert gone_within(workers, 5), "workers outlived the stop"
    saved = load_results(out)
    assert 0 < len(saved) < len(long_reference)
    store = ResultStore(out)  # the lock was released
    store.open(load_study(long_study))
    store.close()
    resumed = run_study(long_study, out, workers=2, progress=False)
    pd.testing.assert_frame_equal(long_reference, resumed)


TOGETHER = """
import sys
from kinetrack.studies import load_study, reading_variant, run_studies
study = load_study(sys.argv[1])
family = [study, reading_variant(study, "briefed")]
run_studies(family, [f"{sys.argv[3]}/{s.name}" for s in family], workers=int(sys.argv[5]))
"""


def test_studies_run_together_save_every_finished_run_on_a_signal(
    long_study, long_reference, tmp_path
):
    """A study and its briefed reading, sharing their simulations: SIGTERM saves what
    finished in both stores, and the same call resumes each to its table alone."""
    briefed = reading_variant(load_study(long_study), "briefed")
    alone = run_study(briefed, tmp_path / "alone", workers=2, progress=False)
    child = StudyProcess(long_study, tmp_path, code=TOGETHER)
    child.wait_for_progress()
    workers = child.workers()
    started = time.monotonic()
    child.proc.send_signal(signal.SIGTERM)
    code = child.finish()
    assert time.monotonic() - started < 15, "the stop was not prompt"
    assert code != 0 and gone_within(workers, 5)
    stores = [tmp_path / "long", tmp_path / briefed.name]
    saved = [set(load_results(store)["run_id"]) for store in stores]
    assert 0 < len(saved[0]) < len(long_reference)
    assert saved[0] == saved[1]  # each task gave both studies their records of its runs
    tables = run_studies([load_study(long_study), briefed], stores, workers=2, progress=False)
    pd.testing.assert_frame_equal(long_reference, tables[0])
    pd.testing.assert_frame_equal(alone, tables[1])


def test_workers_exit_soon_after_their_parent_is_killed(long_study, long_reference, tmp_path):
    out = tmp_path / "store"
    child = StudyProcess(long_study, out)
    child.wait_for_progress()
    workers = child.workers()
    assert workers
    child.proc.send_signal(signal.SIGKILL)
    child.finish()
    assert gone_within(workers, 5), "workers kept running after SIGKILL of the parent"
    resumed = run_study(long_study, out, workers=2, progress=False)  # lock died with it
    pd.testing.assert_frame_equal(long_reference, resumed)


def _damage(path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def test_an_unreadable_part_is_moved_aside_and_its_runs_recomputed(
    reference_table, small_study, tmp_path, capsys
):
    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False, batch_size=10)
    parts = sorted((out / "parts").glob("part-*.parquet"))
    assert len(parts) > 2
    _damage(parts[1])
    (out / "parts" / "part-000099.parquet").write_bytes(b"")  # an empty file, too
    (out / RESULTS_FILE).unlink()
    unreadable = []
    partial = load_results(out, unreadable)
    assert len(partial) < len(reference_table) and len(unreadable) == 2
    resumed = run_study(small_study, out, workers=1, progress=False)
    pd.testing.assert_frame_equal(reference_table, resumed)
    moved = sorted(p.name for p in (out / "parts" / CORRUPT_DIR).iterdir())
    assert moved == [parts[1].name, "part-000099.parquet"]  # kept, never deleted
    assert "2 unreadable part file(s) moved to" in capsys.readouterr().err


def test_a_damaged_results_file_falls_back_to_the_parts(reference_table, small_study, tmp_path):
    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False)
    _damage(out / RESULTS_FILE, keep=0.3)
    unreadable = []
    table = load_results(out, unreadable)
    assert unreadable == [out / RESULTS_FILE]
    pd.testing.assert_frame_equal(reference_table, table)


def test_analyze_reports_unreadable_parts_and_incomplete_stores(
    reference_table, small_study, tmp_path, cli
):
    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False, batch_size=10)
    (out / RESULTS_FILE).unlink()
    parts = sorted((out / "parts").glob("part-*.parquet"))
    _damage(parts[0])
    code, stdout, err = cli("analyze", out, "--out", tmp_path / "report")
    assert code == 0, err
    assert "cannot be read and was skipped" in stdout
    assert "study small is incomplete" in stdout
    markdown = (tmp_path / "report" / "report.md").read_text()
    assert "PARTIAL DATA" in markdown and f"of {len(reference_table)} runs" in markdown
    table = pd.read_csv(tmp_path / "report" / "tables" / "small_condition_means.csv")
    assert table["partial_data"].str.contains("runs").all()


def test_a_store_whose_every_file_is_damaged_says_so(small_study, tmp_path, cli):
    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False, batch_size=10)
    for path in [out / RESULTS_FILE, *(out / "parts").glob("part-*.parquet")]:
        _damage(path)
    code, _, err = cli("analyze", out, "--out", tmp_path / "report")
    assert code == 2 and err.count("\n") == 1, err
    assert "holds no finished runs it can read" in err and "results.parquet" in err
    assert "cannot be read" in err and "yet" not in err
    assert not (tmp_path / "report").exists()


def test_two_stores_of_one_study_are_refused(small_study, tmp_path, cli):
    for name in ("a", "b"):
        run_study(small_study, tmp_path / name, workers=1, progress=False)
    code, _, err = cli("analyze", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "r")
    assert code == 2 and "holds study 'small', as does" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


HOLD = """
import sys, time
from kinetrack.studies.spec import load_study
from kinetrack.studies.store import ResultStore
from kinetrack.config import ConfigError
start = float(sys.argv[3])
while time.time() < start:
    time.sleep(0.001)
store = ResultStore(sys.argv[2])
try:
    store.open(load_study(sys.argv[1]))
except ConfigError:
    print("busy", flush=True)
    sys.exit(0)
print("owner", flush=True)
time.sleep(float(sys.argv[4]))
"""


def _holders(study, out, count: int, hold: float) -> list[subprocess.Popen]:
    start = time.time() + 1.5
    return [
        subprocess.Popen(
            [sys.executable, "-c", HOLD, str(study), str(out), str(start), str(hold)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(count)
    ]


def test_only_one_process_owns_a_store(small_study, tmp_path):
    """The owner holds the store until the test has every answer, so a contender that
    the OS starts late cannot find it free: the outcome does not depend on scheduling."""
    out = tmp_path / "store"
    procs = _holders(small_study, out, 4, hold=120.0)
    try:
        answers = sorted(p.stdout.readline().strip() for p in procs)
    finally:
        for p in procs:
            p.kill()
            p.communicate(timeout=60)
    assert answers == ["busy", "busy", "busy", "owner"]


def test_a_dead_owner_frees_the_store_at_once(small_study, tmp_path):
    out = tmp_path / "store"
    (owner,) = _holders(small_study, out, 1, hold=60.0)
    assert owner.stdout.readline().strip() == "owner"
    with pytest.raises(ConfigError, match=r"is in use by process \d+"):
        run_study(small_study, out, workers=1, progress=False)
    owner.kill()
    owner.wait()
    table = run_study(small_study, out, workers=1, progress=False)  # no pid guessing
    assert len(table) == 48


class FakeServer:
    """A TCP server on loopback that is not a Dask scheduler: silent, or greeting with text."""

    def __init__(self, greeting: bytes | None) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen()
        self.port = self.sock.getsockname()[1]
        self.greeting = greeting
        self.connections = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        try:
            while True:
                conn, _ = self.sock.accept()
                self.connections.append(conn)
                if self.greeting:
                    conn.sendall(self.greeting)
        except OSError:
            return

    def close(self) -> None:
        for conn in self.connections:
            conn.close()
        self.sock.close()


@pytest.mark.parametrize(
    "greeting", [None, b"SSH-2.0-OpenSSH_9.6\r\n", b"HTTP/1.1 400 Bad Request\r\n\r\n"]
)
def test_a_server_that_is_not_a_scheduler_is_refused_in_bounded_time(greeting):
    server = FakeServer(greeting)
    try:
        started = time.monotonic()
        with pytest.raises(ConfigError, match="does not answer like a Dask scheduler"):
            probe_scheduler(f"tcp://127.0.0.1:{server.port}", timeout=1.0)
        assert time.monotonic() - started < 3
    finally:
        server.close()


@pytest.mark.parametrize(
    ("address", "needle"),
    [
        ("notanaddress", "needs a host and a port"),
        ("http://127.0.0.1:8787", "that is a web address"),
        ("ftp://127.0.0.1:21", "scheme must be tcp or tls"),
        ("tcp://127.0.0.1:99999", "needs a host and a port"),
        ("tcp://127.0.0.1:1", "cannot be reached"),
    ],
)
def test_bad_scheduler_addresses(address, needle):
    with pytest.raises(ConfigError, match=needle):
        probe_scheduler(address, timeout=1.0)


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert probe_scheduler(address) == address


def test_damaged_study_json_is_one_clear_error(small_study, tmp_path, cli):
    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False)
    (out / "study.json").write_text("{not json")
    code, _, err = cli("study", "run", small_study, "--out", out)
    assert code == 2 and "study.json is damaged" in err and err.count("\n") == 1
    code, _, err = cli("analyze", out, "--out", tmp_path / "r")
    assert code == 2 and "study.json is damaged" in err
    shutil.rmtree(out / "parts")  # what the message says to do is enough to start afresh


def test_a_full_disk_is_one_clear_error_and_the_study_resumes(
    reference_table, small_study, tmp_path, monkeypatch, cli
):
    import errno

    from kinetrack.studies import store as store_module

    real = store_module.pq.write_table

    def full_after(writes: int):
        calls = {"n": 0}

        def write(table, where, **kwargs):
            calls["n"] += 1
            if calls["n"] > writes:
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(table, where, **kwargs)

        return write

    out = tmp_path / "store"
    monkeypatch.setattr(store_module.pq, "write_table", full_after(2))
    with pytest.raises(ConfigError, match=r"cannot write a part of \d+ finished runs"):
        run_study(small_study, out, workers=1, progress=False, batch_size=10)
    assert len(list((out / "parts").glob("*.parquet"))) == 2
    assert not list((out / "parts").glob("*.tmp"))  # nothing half-written looks complete
    monkeypatch.setattr(store_module.pq, "write_table", full_after(1))  # the part, not results
    code, _, err = cli("study", "run", small_study, "--out", out, "--workers", "1", "--quiet")
    assert code == 2 and err.count("\n") == 1
    assert "No space left on device" in err and "run the same command to finish" in err
    monkeypatch.setattr(store_module.pq, "write_table", real)
    resumed = run_study(small_study, out, workers=1, progress=False)
    pd.testing.assert_frame_equal(reference_table, resumed)


def test_a_worker_killed_mid_study_costs_time_not_runs(long_study, long_reference, tmp_path):
    """A local worker that dies (the OOM killer's SIGKILL) breaks the pool: a new one is
    started, the lost tasks run again, and the table is the uninterrupted one."""
    from kinetrack.studies.executors import LocalExecutor

    class KillingLocalExecutor(LocalExecutor):
        killed = False
        pools = 0

        def _pool(self):
            self.pools += 1
            return super()._pool()

        def map_unordered(self, func, tasks):
            for result in super().map_unordered(func, tasks):
                if not self.killed:
                    workers = [  # a study worker, not one of multiprocessing's
                        p  # own helper processes
                        for p in psutil.Process().children()
                        if not any(
                            helper in " ".join(p.cmdline())
                            for helper in ("resource_tracker", "forkserver")
                        )
                    ]
                    assert workers
                    workers[0].kill()
                    self.killed = True
                yield result

    executor = KillingLocalExecutor(workers=2)
    table = run_study(long_study, tmp_path / "store", executor, progress=False)
    assert executor.killed and executor.pools == 2  # the broken pool was replaced once
    pd.testing.assert_frame_equal(long_reference, table)


def test_workers_that_skip_teardown_still_deliver_every_result():
    """Workers end without the interpreter's teardown (executors.skip_teardown): the last
    results, large ones too, still reach the parent, and the workers are gone after."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from kinetrack.studies.executors import skip_teardown

    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(2, mp_context=context, initializer=skip_teardown)
    futures = [pool.submit(os.urandom, 4_000_000 + i) for i in range(4)]
    processes = list(pool._processes.values())
    pool.shutdown(wait=True)
    assert [len(f.result()) for f in futures] == [4_000_000 + i for i in range(4)]
    assert processes and all(p.exitcode == 0 for p in processes)
