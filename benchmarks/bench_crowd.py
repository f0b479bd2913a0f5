"""A crowd replay's time and memory: ``python benchmarks/bench_crowd.py``.

1,000 pedestrians, each logged for about a minute of an hour at 10 Hz
(``examples/crowd.py``), replayed by ``kinetrack tracks`` at dt = 0.1 s: 36,001 steps.
The bounds (issue "real logs as they are"): under 10 s wall, start-up included, and
memory bounded by the grid and the log, not by agents x steps. The second is checked by
replaying the same number of agents over two hours: agents x steps doubles (a dense
position array would grow by 576 MB), the log does not, and the peak must grow by less
than a quarter of that array. Prints a table and exits 1 if a bound is missed.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe

HERE = Path(__file__).parent
WALL_LIMIT_S = 10.0
SETTINGS = ["--arena-side", "80", "--comm-radius", "10", "--sense-radius", "5"]
PEAK = (
    "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
    "stdout=subprocess.DEVNULL); "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024)"
)


def peak_and_wall(command: list[str]) -> tuple[float, float]:
    """Wall time [s] and peak resident memory [bytes] of a command."""
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", PEAK, *command], check=True, capture_output=True, text=True
    )
    return time.perf_counter() - start, float(done.stdout.strip())


def main() -> int:
    sys.path.insert(0, str(HERE.parent / "examples"))
    from crowd import crowd_log

    exe = [str(kinetrack_exe())]
    rows, failed = [], False
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        tiny = folder / "tiny.csv"
        tiny.write_text("t,id,x,y\n0,a,1,1\n1,a,2,1\n0,b,5,5\n1,b,6,5\n0,T,3,3\n1,T,4,4\n")
        _, base = peak_and_wall([*exe, "tracks", str(tiny), "--target-id", "T"])
        cases = {}
        for hours in (1, 2):
            log = folder / f"crowd_{hours}h.parquet"
            frame = crowd_log(log, agents=1000, duration=3600.0 * hours, rate=10.0)
            command = [*exe, "tracks", str(log), "--target-id", "person", *SETTINGS]
            peak_and_wall(command)  # compile caches and page cache warm
            wall, peak = peak_and_wall(command)
            steps = int(36000 * hours) + 1
            cases[hours] = (wall, peak)
            rows.append((f"1000 agents, {hours} h", len(frame), 1000 * steps, wall, peak))
    dense = 1000 * 36001 * 16  # a (steps, agents, 2) float64 array of one hour
    growth = cases[2][1] - cases[1][1]
    print(f"{'case':<20}{'samples':>10}{'agents x steps':>16}{'wall [s]':>10}{'peak [MB]':>11}")
    for name, samples, cells, wall, peak in rows:
        print(f"{name:<20}{samples:>10,}{cells:>16,}{wall:>10.2f}{peak / 1e6:>11.0f}")
    print(f"start-up of a two-robot replay: peak {base / 1e6:.0f} MB")
    print(
        f"peak growth from 1 h to 2 h: {growth / 1e6:.0f} MB "
        f"(a dense position array of one hour: {dense / 1e6:.0f} MB)"
    )
    if cases[1][0] > WALL_LIMIT_S:
        print(f"FAIL: one hour took {cases[1][0]:.1f} s (limit {WALL_LIMIT_S:g} s)")
        failed = True
    if growth > 0.25 * dense:
        print("FAIL: memory grows with agents x steps")
        failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
