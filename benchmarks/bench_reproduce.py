"""Full ``kinetrack reproduce`` wall time: every study and analysis from an empty store.

Run with ``python benchmarks/bench_reproduce.py [--quick]``. Target on the 2-core
machine: under 3 minutes for the full run.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe, warm_cache


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    exe = kinetrack_exe()
    out = Path(tempfile.mkdtemp(prefix="kinetrack-reproduce-")) / "report"
    warm_cache()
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
