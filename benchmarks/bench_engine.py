"""Engine speed: ns per robot-step on one core, and the factorial study's projected time.

Run with ``python benchmarks/bench_engine.py`` (``--quick`` for a shorter pass). Every
timing is the best of ``--repeats`` runs on one core (one thread), with every metric of
docs/model.md section 6 on and ``pairwise`` exchange. Constant density keeps Lambda ~ 1.26 by
scaling the arena side as ``L = 100 sqrt(N / 40)``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

from kinetrack import make_scenario, simulate_run
from kinetrack.studies.catalog import factorial_levels

TARGET_NS_BASE = 110.0


def time_run(scenario, repeats: int) -> float:
    """Best wall time [s] of one run over ``repeats`` (after a warm-up run)."""
    simulate_run(scenario, replicate=99)
    best = math.inf
    for r in range(repeats):
        start = time.perf_counter()
        simulate_run(scenario, replicate=r)
        best = min(best, time.perf_counter() - start)
    return best


def ns_per_robot_step(scenario, repeats: int) -> float:
    return time_run(scenario, repeats) / (scenario.n_robots * scenario.n_steps) * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer steps for large N")
    args = parser.parse_args()
    budget = 2e6 if args.quick else 2e7  # robot-steps per timed run

    rows = []
    for label, n in [("base", 40)] + [("density", n) for n in (10, 100, 1000, 10000, 100000)]:
        side = 100.0 * math.sqrt(n / 40)
        steps = int(min(2000, max(100, budget // n)))
        sc = make_scenario(n_robots=n, arena_side=side, duration=round(steps * 0.1, 10))
        ns = ns_per_robot_step(sc, args.repeats)
        rows.append((label, n, side, sc.coverage, steps, ns))

    print("\nkinetrack engine benchmark (one core, pairwise, all metrics)")
    print(
        f"{'case':<8} {'N':>7} {'L [m]':>8} {'Lambda':>7} {'steps':>6} "
        f"{'ns/robot-step':>14} {'robot-steps/s':>14}"
    )
    for label, n, side, lam, steps, ns in rows:
        print(
            f"{label:<8} {n:>7} {side:>8.1f} {lam:>7.3f} {steps:>6} {ns:>14.1f} {1e9 / ns:>14.3g}"
        )
    by_n = {n: ns for label, n, *_, ns in rows if label == "density"}
    base_ns = rows[0][-1]
    print(
        f"\nbase N=40: {base_ns:.1f} ns/robot-step (target <= {TARGET_NS_BASE:.0f}): "
        f"{'met' if base_ns <= TARGET_NS_BASE else 'NOT met'}"
    )
    ratio = by_n[100000] / by_n[1000]
    print(
        f"N=100000 / N=1000 per robot-step: {ratio:.2f}x (target <= 1.5x): "
        f"{'met' if ratio <= 1.5 else 'NOT met'}"
    )

    # Projected factorial: 256 conditions x 10 seeds x 2000 steps. Time every condition
    # once over 200 steps, scale by 10 steps-factor and 10 replicates, divide by cores.
    cores = os.cpu_count() or 1
    total = 0.0
    for values in factorial_levels():
        sc = make_scenario(**values, duration=20.0)
        simulate_run(sc)  # warm caches
        start = time.perf_counter()
        simulate_run(sc, replicate=1)
        total += (time.perf_counter() - start) * 10 * 10
    print(
        f"projected factorial (2560 runs x 2000 steps): {total:.1f} s on one core, "
        f"{total / cores:.1f} s on this machine's {cores} cores"
    )


if __name__ == "__main__":
    main()
