"""Full ``kinetrack reproduce`` wall time: every study and analysis from an empty store.

Run with ``python benchmarks/bench_reproduce.py [--quick]``. Target on the 2-core
machine: under 3 minutes for the full run.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    exe = Path(sys.executable).with_name("kinetrack")
    out = Path(tempfile.mkdtemp(prefix="kinetrack-reproduce-")) / "report"
    subprocess.run(
        [str(exe), "run", "--replicates", "1", "--duration", "1"], check=True, capture_output=True
    )  # warm the numba cache
    command = [str(exe), "reproduce", "--out", str(out), "--quiet"] + (["--quick"] * args.quick)
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    wall = time.perf_counter() - start
    shutil.rmtree(out.parent)
    label = "reproduce --quick" if args.quick else "reproduce"
    target = 120 if args.quick else 180
    print(f"\n{'command':<20} {'wall [s]':>9} {'target [s]':>11}")
    print(f"{label:<20} {wall:>9.1f} {target:>11} {'met' if wall <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
