"""Every benchmark, one after another: ``python benchmarks/run_all.py [--quick]``.

Prints the engine table (ns per robot-step), the factorial study's wall time and peak
memory, and the full reproduce wall time. ``--quick`` shortens the engine pass and runs
``reproduce --quick``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main() -> None:
    quick = ["--quick"] if "--quick" in sys.argv[1:] else []
    for script in ("bench_engine.py", "bench_study.py", "bench_reproduce.py"):
        flags = quick if script != "bench_study.py" else []
        subprocess.run([sys.executable, str(HERE / script), *flags], check=True)


if __name__ == "__main__":
    main()
