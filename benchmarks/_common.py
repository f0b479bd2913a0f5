"""Shared helpers of the benchmark scripts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def kinetrack_exe() -> Path:
    """The ``kinetrack`` console script of the running interpreter's environment."""
    return Path(sys.executable).with_name("kinetrack")


def warm_cache() -> None:
    """Compile (or load) the numba kernels once, so no timing includes compilation."""
    subprocess.run(
        [str(kinetrack_exe()), "run", "--replicates", "1", "--duration", "1"],
        check=True,
        capture_output=True,
    )
