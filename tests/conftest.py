"""Shared fixtures. ``KINETRACK_TEST_SEED`` picks the seed; the tests must pass for any.

Hypothesis runs from one profile: derandomized (each test draws the same examples every
run, so the suite's length and outcome do not depend on luck), no example database (a
failure found once is not replayed silently in later runs), and no deadline (the first
call of a kernel loads numba's cache). ``HYPOTHESIS_PROFILE=explore`` draws afresh.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).parent))  # makes tests/naive.py importable

settings.register_profile(
    "kinetrack",
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("explore", database=None, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "kinetrack"))


def pytest_sessionstart(session):
    """Before pytest-xdist starts its workers, compile the kernels (tests/warmup.py), its
    parts side by side: each kernel is compiled once, not once per worker."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    script = Path(__file__).with_name("warmup.py")
    parts = ("paper", "options", "maps")
    jobs = [subprocess.Popen([sys.executable, str(script), part]) for part in parts]
    failed = [part for part, job in zip(parts, jobs, strict=True) if job.wait() != 0]
    if failed:  # the tests that reach these kernels will say what is wrong
        print(f"kinetrack warm-up failed: {', '.join(failed)}", file=sys.stderr)


@pytest.fixture(scope="session")
def seed() -> int:
    """Study seed for statistical tests (default 2026; set KINETRACK_TEST_SEED to vary)."""
    return int(os.environ.get("KINETRACK_TEST_SEED", "2026"))


@pytest.fixture
def cli(capsys):
    """Run ``kinetrack ARGS...`` in-process; returns ``(exit status, stdout, stderr)``."""
    from kinetrack.cli import main

    def run(*args):
        with pytest.raises(SystemExit) as info:
            main([str(a) for a in args])
        out, err = capsys.readouterr()
        return info.value.code, out, err

    return run


SMALL = textwrap.dedent("""
    name = "small"
    seed = {seed}
    replicates = 3
    protocols = ["none", "pairwise"]
    [base]
    duration = {duration}
    [grid]
    n_robots = [20, 60]
    comm_radius = [5.0, 10.0, 15.0]
    [sweeps]
    target_speed = [1.0, 4.0]
""")


@pytest.fixture
def small_study(tmp_path, seed):
    path = tmp_path / "small.toml"
    path.write_text(SMALL.format(seed=seed, duration=60.0))
    return path


@pytest.fixture
def reference_table(small_study, tmp_path):
    from kinetrack.studies.runner import run_study

    return run_study(small_study, tmp_path / "reference", workers=1, progress=False)


def pytest_report_header(config):
    return f"kinetrack test seed: {os.environ.get('KINETRACK_TEST_SEED', '2026')}"


def shared_dir(tmp_path_factory, name: str) -> tuple[Path, Path]:
    """A folder every pytest-xdist worker of this session sees, and its lock file."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' base folders share this parent
    return root / name, root / f"{name}.lock"


@pytest.fixture(scope="session")
def quick_extended_report(tmp_path_factory) -> Path:
    """``kinetrack reproduce --quick --extended`` once per session, shared by every test
    that reads a report (and across xdist workers: the first builds it under a lock, the
    others wait and reuse it). Tests copy it before they change anything in it."""
    from kinetrack.cli import main

    out, lock_path = shared_dir(tmp_path_factory, "quick-extended-report")
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "report.md").exists():
            args = ["reproduce", "--out", str(out), "--quick", "--extended", "--quiet"]
            with pytest.raises(SystemExit) as info:
                main([*args, "--workers", "2"])
            assert info.value.code == 0
    return out
