"""Inverse design against the truth, and its time: ``python benchmarks/bench_design.py``.

1. The truth at the base condition: the mean error of every team size from 56 to 80 by
   brute force (200 replicates a size, a seed family of its own), and the smallest size
   whose error is at most 0.15.
2. ``design --target-error 0.15 --vary n_robots`` under five study seeds: each answer must
   meet the target in truth (its brute-force error at most 0.15 plus two of its standard
   errors) and lie within 5% of the true smallest size; the median time must be under
   10 s.
3. The same question on the bundled cave with line of sight (error 0.3, under 60 s) and
   for a mixed team of scouts and relays with lossy links (relays sized, error 0.22,
   under 30 s).

Prints a table and exits 1 if a bound is missed. ``--quick`` skips the brute force and
reads the truth from ``--truth FILE`` (written by a full run).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from kinetrack import load_scenario, make_scenario, simulate
from kinetrack.design.inverse import design

TARGET = 0.15
SIZES = range(56, 81)
TRUTH_REPLICATES = 200
TRUTH_SEED = 777
SEEDS = (11, 22, 33, 44, 55)
MIXED = """
link_success = 0.7
[[groups]]
name = "scouts"
count = 20
robot_speed = 3.0
sense_radius = 6.0
comm_radius = 6.0
[[groups]]
name = "relays"
count = 20
robot_speed = 1.0
sense_radius = 2.0
comm_radius = 18.0
"""


def truth() -> dict[int, tuple[float, float]]:
    """Mean error and its standard error of every size, by brute force."""
    table = {}
    for n in SIZES:
        errors = simulate(make_scenario(n_robots=n), TRUTH_REPLICATES, TRUTH_SEED)["error"]
        table[n] = (float(errors.mean()), float(errors.std(ddof=1) / np.sqrt(errors.size)))
    return table


def timed(scenario, target: float, seed: int):
    start = time.perf_counter()
    result = design(scenario, target, "n_robots", seed=seed)
    return result, time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="read the truth from --truth")
    parser.add_argument("--truth", type=Path, default=None, help="truth JSON to read or write")
    args = parser.parse_args()
    simulate(make_scenario(duration=1.0), 2, 1)  # compile once, outside every timing
    if args.quick:
        table = {int(k): tuple(v) for k, v in json.loads(args.truth.read_text()).items()}
    else:
        start = time.perf_counter()
        table = truth()
        print(f"truth: {len(SIZES)} sizes x {TRUTH_REPLICATES} replicates in "
              f"{time.perf_counter() - start:.0f} s")  # fmt: skip
        if args.truth is not None:
            args.truth.write_text(json.dumps(table))
    smallest = min(n for n, (error, _) in table.items() if error <= TARGET)
    print(f"true smallest team with mean error <= {TARGET}: {smallest} "
          f"(error {table[smallest][0]:.4f} +- {table[smallest][1]:.4f})")  # fmt: skip
    failed = False
    times = []
    print(f"{'seed':>6}{'answer':>8}{'interval':>10}{'runs':>7}{'time [s]':>10}"
          f"{'true error':>12}{'vs smallest':>13}  verdict")  # fmt: skip
    for seed in SEEDS:
        result, seconds = timed(make_scenario(), TARGET, seed)
        times.append(seconds)
        answer = int(result.confirmed_value)
        error, se = table.get(answer, (float("nan"), float("nan")))
        meets = error <= TARGET + 2 * se
        close = abs(answer - smallest) <= 0.05 * smallest
        low, high = result.interval
        verdict = "ok" if meets and close else "MISSED"
        failed |= verdict != "ok"
        print(f"{seed:>6}{answer:>8}{f'{low:g}-{high:g}':>10}{result.runs:>7}{seconds:>10.1f}"
              f"{error:>12.4f}{answer / smallest - 1:>+13.1%}  {verdict}")  # fmt: skip
    median = statistics.median(times)
    print(f"median time {median:.1f} s (limit 10 s)")
    failed |= median > 10.0
    cases = (
        ("cave map, line of sight", make_scenario(map_name="cave", line_of_sight=True), 0.3, 60),
        ("scouts and relays, p = 0.7", _mixed(), 0.22, 30),
    )
    for name, scenario, target, limit in cases:
        result, seconds = timed(scenario, target, 2026)
        verdict = "ok" if seconds <= limit else "MISSED"
        failed |= verdict != "ok"
        print(f"{name}: {result.message} [{seconds:.1f} s, limit {limit} s: {verdict}]")
    return 1 if failed else 0


def _mixed():
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as handle:
        handle.write(MIXED)
    try:
        return load_scenario(handle.name)
    finally:
        Path(handle.name).unlink()


if __name__ == "__main__":
    sys.exit(main())
