"""The fixed cost of one run: a 2-step ``simulate_run`` of the base condition [ms].

Run with ``python benchmarks/bench_run_cost.py``. ``--baseline DIR`` (repeatable) times
other source trees (``DIR/src``, the same environment) in alternating rounds with this
one (``--rounds``, default 3). Each timing runs in a fresh process on one core: 50 runs to
warm up, then the best of 15 passes of 400 runs, each a new seed key. Rows: the paper's
robots (crw) and lawnmower robots (no heading noise). Target: at most 0.2 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

TARGET_MS = 0.2
MOTIONS = ("crw", "lawnmower")

CODE = """
import time
from kinetrack import make_scenario, simulate_run
for motion in {motions!r}:
    sc = make_scenario(duration=0.2, robot_motion=motion)
    assert sc.n_steps == 2
    for r in range(50):
        simulate_run(sc, replicate=r)
    best = float("inf")
    for _ in range(15):
        start = time.perf_counter()
        for r in range(400):
            simulate_run(sc, replicate=r)
        best = min(best, (time.perf_counter() - start) / 400)
    print(motion, best * 1e3)
"""


def time_tree(src: str) -> dict[str, float]:
    """Best ms per 2-step run, by robot motion, of the tree whose package is in ``src``."""
    env = {**os.environ, "PYTHONPATH": src, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-c", CODE.format(motions=MOTIONS)]
    if hasattr(os, "sched_setaffinity"):  # one core, as the engine table
        command = ["taskset", "-c", "0", *command]
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return {
        motion: float(ms)
        for motion, ms in (line.split() for line in done.stdout.split("\n") if line)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--baseline", action="append", default=[], help="another source tree")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    here = str(Path(__file__).resolve().parent.parent / "src")
    trees = {**{tree: str(Path(tree) / "src") for tree in args.baseline}, "this tree": here}
    times: dict[str, dict[str, list[float]]] = {t: {m: [] for m in MOTIONS} for t in trees}
    for _ in range(args.rounds):
        for tree, src in trees.items():
            for motion, ms in time_tree(src).items():
                times[tree][motion].append(ms)
    print("\nfixed cost of a run: 2-step simulate_run, base condition, one core [ms]")
    print(f"{'tree':<28} {'motion':<10} {'best':>7} {'median':>7}  rounds")
    for tree, by_motion in times.items():
        for motion, values in by_motion.items():
            rounds = ", ".join(f"{v:.3f}" for v in values)
            print(
                f"{tree:<28} {motion:<10} {min(values):>7.3f} "
                f"{statistics.median(values):>7.3f}  {rounds}"
            )
    best = min(times["this tree"]["crw"])
    verdict = "met" if best <= TARGET_MS else "NOT met"
    print(f"\nthis tree, crw: {best:.3f} ms (target <= {TARGET_MS} ms): {verdict}")


if __name__ == "__main__":
    main()
