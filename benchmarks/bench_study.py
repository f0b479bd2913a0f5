"""The full ``factorial`` study end to end through ``kinetrack study run``.

Run with ``python benchmarks/bench_study.py [--workers K]``. Prints wall time and the peak
memory of the whole process tree (the CLI and its workers, summed RSS sampled every 100 ms).
Targets on the 2-core machine: at most 20 s wall and under 1 GB.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe, warm_cache

PAGE = os.sysconf("SC_PAGE_SIZE")


def tree_rss(root: int) -> int:
    """Summed resident memory [bytes] of ``root`` and all its descendants (Linux /proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            statm = (entry / "statm").read_text().split()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(parent, []).append(int(entry.name))
        rss[int(entry.name)] = int(statm[1]) * PAGE
    total, stack = 0, [root]
    while stack:
        pid = stack.pop()
        total += rss.get(pid, 0)
        stack += children.get(pid, [])
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--study", default="factorial")
    args = parser.parse_args()
    exe = kinetrack_exe()
    out = Path(tempfile.mkdtemp(prefix="kinetrack-bench-")) / "store"
    warm_cache()
    start = time.perf_counter()
    proc = subprocess.Popen(
        [
            str(exe),
            "study",
            "run",
            args.study,
            "--out",
            str(out),
            "--workers",
            str(args.workers),
            "--quiet",
        ]
    )
    peak = 0
    while proc.poll() is None:
        peak = max(peak, tree_rss(proc.pid))
        time.sleep(0.1)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"study run failed with status {proc.returncode}")
    shutil.rmtree(out.parent)
    print(f"\n{'study':<12} {'workers':>7} {'wall [s]':>9} {'peak memory [MB]':>17}")
    print(f"{args.study:<12} {args.workers:>7} {wall:>9.1f} {peak / 2**20:>17.0f}")
    print(
        f"targets: wall <= 20 s ({'met' if wall <= 20 else 'NOT met'}), "
        f"peak < 1024 MB ({'met' if peak < 2**30 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
