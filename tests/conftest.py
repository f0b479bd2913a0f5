"""Shared fixtures. ``KINETRACK_TEST_SEED`` picks the seed; the tests must pass for any."""

from __future__ import annotations

import os
import sys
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


def pytest_report_header(config):
    return f"kinetrack test seed: {os.environ.get('KINETRACK_TEST_SEED', '2026')}"
