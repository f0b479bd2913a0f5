"""Shared fixtures. ``KINETRACK_TEST_SEED`` picks the seed; the tests must pass for any."""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # makes tests/naive.py importable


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
