"""``kinetrack reproduce`` wall time: every study and analysis from an empty store.

Run with ``python benchmarks/bench_reproduce.py [--quick] [--extended]``: ``--extended``
times ``reproduce --extended`` beside the default in the same run. Targets on the 2-core
machine: 3 minutes for the full run (with or without ``--extended``), 40 s for
``--extended --quick``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe, warm_cache

TARGETS = {  # (quick, extended) -> target wall time [s]
    (False, False): 180,
    (True, False): 120,
    (False, True): 180,
    (True, True): 40,
}


def time_reproduce(exe: Path, quick: bool, extended: bool) -> float:
    """Wall time [s] of one reproduce from an empty store."""
    out = Path(tempfile.mkdtemp(prefix="kinetrack-reproduce-")) / "report"
    command = [str(exe), "reproduce", "--out", str(out), "--quiet"]
    command += ["--quick"] * quick + ["--extended"] * extended
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    wall = time.perf_counter() - start
    shutil.rmtree(out.parent)
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--extended", action="store_true")
    args = parser.parse_args()
    exe = kinetrack_exe()
    warm_cache()
    cases = [False, True] if args.extended else [False]
    print(f"\n{'command':<34} {'wall [s]':>9} {'target [s]':>11}")
    for extended in cases:
        wall = time_reproduce(exe, args.quick, extended)
        label = "reproduce" + " --quick" * args.quick + " --extended" * extended
        target = TARGETS[(args.quick, extended)]
        print(f"{label:<34} {wall:>9.1f} {target:>11} {'met' if wall <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
