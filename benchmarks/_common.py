"""Shared helpers of the benchmark scripts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def kinetrack_exe() -> Path:
    """The ``kinetrack`` console script of the running interpreter's environment."""
    return Path(sys.executable).with_name("kinetrack")


WARM = (
    "from kinetrack import make_scenario, simulate_run\n"
    "simulate_run(make_scenario(duration=1.0))\n"
    "simulate_run(make_scenario(duration=1.0, n_targets=2), contacts=True)\n"
    "simulate_run(make_scenario(duration=1.0, map_name='cave', line_of_sight=True))\n"
)


def warm_cache() -> None:
    """Compile (or load) the numba kernels once (the paper's model, the options and the
    map's), so no timing includes compilation."""
    subprocess.run(
        [str(kinetrack_exe()), "run", "--replicates", "1", "--duration", "1"],
        check=True,
        capture_output=True,
    )
    python = Path(kinetrack_exe()).parent / "python"
    subprocess.run([str(python), "-c", WARM], check=True, capture_output=True)
