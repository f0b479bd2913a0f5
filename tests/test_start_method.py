"""How local workers start (:func:`kinetrack.studies.executors.start_method`): forked on
Linux from a process with one thread, else spawned; a forked worker keeps none of its
parent's store locks or signal handlers, and the runs are the same either way.

pytest-xdist's workers run a thread of their own, so their pools always spawn: the
forked cases run in a fresh interpreter, with one thread until the test starts more.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="fork is used on Linux only")

PROBE = textwrap.dedent('''
    import os
    import signal
    import sys


    def probe():
        """What this worker inherited."""
        links = []
        for fd in os.listdir("/proc/self/fd"):
            try:
                links.append(os.readlink(f"/proc/self/fd/{fd}"))
            except OSError:
                pass
        return {
            "forked": "xml.dom.minidom" in sys.modules,  # imported by the parent alone
            "holds_lock": any(link.endswith("/.lock") for link in links),
            "sigterm_default": signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
        }
''')

SCRIPT = textwrap.dedent("""
    import fcntl, json, signal, sys, threading
    import xml.dom.minidom
    sys.path.insert(0, sys.argv[1])
    from probe_module import probe
    from kinetrack.studies import executors
    from kinetrack.studies.executors import LocalExecutor
    from kinetrack.studies.runner import run_study
    from kinetrack.studies.spec import load_study
    from kinetrack.studies.store import ResultStore, load_results

    executors.default_workers = lambda: 2  # two cores, on any machine
    answers = {}
    study = load_study(sys.argv[2])
    store = ResultStore(sys.argv[3] + "/held")
    store.open(study)  # this process owns it: forked workers must not keep its lock
    signal.signal(signal.SIGTERM, lambda *_: None)  # as a study's handler would
    with LocalExecutor(2, keep_alive=True) as pool:
        run_study(study, sys.argv[3] + "/forked", pool, progress=False)
        answers["one thread"] = pool.process_pool().submit(probe).result(timeout=120)
    with open(sys.argv[3] + "/held/.lock") as other:  # another open file of the lock
        try:
            fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
            answers["parent still locks"] = False
        except BlockingIOError:
            answers["parent still locks"] = True
    with LocalExecutor(3, keep_alive=True) as pool:
        answers["more workers than cores"] = pool.process_pool().submit(probe).result(120)
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    with LocalExecutor(2, keep_alive=True) as pool:
        run_study(study, sys.argv[3] + "/spawned", pool, progress=False)
        answers["two threads"] = pool.process_pool().submit(probe).result(timeout=120)
    stop.set()
    thread.join()
    forked = load_results(sys.argv[3] + "/forked")
    spawned = load_results(sys.argv[3] + "/spawned")
    answers["same runs"] = bool(len(forked) > 0 and forked.equals(spawned))
    print(json.dumps(answers))
""")


def test_workers_fork_from_one_thread_keep_no_lock_and_give_the_same_runs(small_study, tmp_path):
    """From a process with one thread, the pool forks: its workers hold no copy of the
    parent's store lock (the parent still holds it), end on SIGTERM whatever handler the
    parent had, and run a study to the same table, bit for bit, as spawned workers do
    (a second thread, or more workers than cores, makes the pool spawn)."""
    (tmp_path / "probe_module.py").write_text(PROBE)
    study = tmp_path / "study.toml"
    study.write_text(small_study.read_text().replace("replicates = 3", "replicates = 1"))
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path), str(study), str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    answers = json.loads(done.stdout.strip().splitlines()[-1])
    assert answers["one thread"] == {
        "forked": True, "holds_lock": False, "sigterm_default": True
    }  # fmt: skip
    assert answers["parent still locks"] is True
    assert answers["more workers than cores"]["forked"] is False
    assert answers["two threads"]["forked"] is False
    assert answers["same runs"] is True
