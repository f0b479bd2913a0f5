"""Every benchmark, one after another: ``python benchmarks/run_all.py [--quick]``.

Prints the engine table (ns per robot-step), a run's fixed cost (a 2-step run), the
factorial study's wall time and peak memory, the full reproduce wall time with and
without ``--extended``, the animation's speed and size, how fast each hostile input is
refused, a crowd replay's time and memory, and inverse design against a brute-force
truth. ``--quick`` shortens the engine pass and runs ``reproduce --quick`` (and
``--quick --extended``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main() -> None:
    quick = ["--quick"] if "--quick" in sys.argv[1:] else []
    scripts = (
        "bench_engine.py",
        "bench_run_cost.py",
        "bench_study.py",
        "bench_reproduce.py",
        "bench_animate.py",
        "bench_hostile.py",
        "bench_crowd.py",
        "bench_design.py",
    )
    for script in scripts:
        flags = quick if script in ("bench_engine.py", "bench_reproduce.py") else []
        if script == "bench_reproduce.py":
            flags = [*flags, "--extended"]
        subprocess.run([sys.executable, str(HERE / script), *flags], check=True)


if __name__ == "__main__":
    main()
