"""Engine speed: ns per robot-step on one core, and the factorial study's projected time.

Run with ``python benchmarks/bench_engine.py`` (``--quick`` for a shorter pass). Every
timing is the best of ``--repeats`` runs on one core (one thread), with every metric of
docs/model.md section 6 on and ``pairwise`` exchange. Constant density keeps Lambda ~ 1.26 by
scaling the arena side as ``L = 100 sqrt(N / 40)``. The option rows run the base condition
with one option on (two groups, four targets, p = 0.5, the contact log, the cave map
with and without line of sight) and give their cost per robot-step as a multiple of the
base timed in the same round (median over 10 rounds; target: at most 1.5x, 2x for the
cave map rows, whose free area holds the same team at 1.5 times the density). N = 1 000 000
is held to 1.5x N = 1000 per robot-step by the median ratio of three rounds timing the two
in turn (the rows of the table are timed apart, minutes away). ``--baseline DIR``
times another source tree's base condition (``DIR/src``) in alternation with this one, for
a before/after ratio measured in one run.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from kinetrack import make_scenario, simulate_run
from kinetrack.studies.catalog import factorial_levels

TARGET_NS_BASE = 110.0


def ns_per_robot_step(scenario, repeats: int, **options) -> float:
    simulate_run(scenario, replicate=99, **options)
    best = math.inf
    for r in range(repeats):
        start = time.perf_counter()
        simulate_run(scenario, replicate=r, **options)
        best = min(best, time.perf_counter() - start)
    return best / (scenario.n_robots * scenario.n_steps) * 1e9


OPTION_ROWS = {
    "2 groups": {
        "groups": [
            {"name": "scouts", "count": 30, "robot_speed": 3.0, "comm_radius": 8.0},
            {"name": "relays", "count": 10, "robot_speed": 1.0, "comm_radius": 14.0},
        ]
    },
    "K = 4 targets": {"n_targets": 4},
    "p = 0.5": {"link_success": 0.5},
    "contact log": {},
    "cave map": {"map_name": "cave"},
    "cave map, line of sight": {"map_name": "cave", "line_of_sight": True},
}


def option_rows(repeats: int, rounds: int = 10) -> tuple[float, list[tuple[str, float, float]]]:
    """The base condition, and it with each option on, timed in turn ``rounds`` times.

    Returns the base's best ns per robot-step and, per option, its best and the median
    over rounds of its ratio to the base timed in the same round: the machine's speed
    drifts, and a ratio within one round is what it does not move.
    """
    cases = {"base": (make_scenario(), {})}
    for label, fields in OPTION_ROWS.items():
        extra = {"contacts": True} if label == "contact log" else {}
        cases[label] = (make_scenario(**fields), extra)
    times: dict[str, list[float]] = {label: [] for label in cases}
    for _ in range(rounds):
        for label, (sc, extra) in cases.items():
            times[label].append(ns_per_robot_step(sc, repeats, **extra))
    base = times.pop("base")
    rows = []
    for label, values in times.items():
        ratios = sorted(v / b for v, b in zip(values, base, strict=True))
        rows.append((label, min(values), ratios[len(ratios) // 2]))
    return min(base), rows


def large_ratio(budget: float, rounds: int = 3) -> tuple[float, float, list[float]]:
    """N = 1000 and N = 1 000 000 at constant density, timed in turn ``rounds`` times.

    Returns each one's best ns per robot-step and the ratio of each round (N = 1e6 over
    the N = 1000 run just before it): the machine's speed drifts, a ratio within a round
    is what it does not move."""
    cases = []
    for n in (1000, 1000000):
        steps = int(min(2000, max(100, budget // n)))
        side = 100.0 * math.sqrt(n / 40)
        cases.append(make_scenario(n_robots=n, arena_side=side, duration=round(steps * 0.1, 10)))
    best = [math.inf, math.inf]
    ratios = []
    for _ in range(rounds):
        times = [ns_per_robot_step(sc, 1) for sc in cases]
        best = [min(b, t) for b, t in zip(best, times, strict=True)]
        ratios.append(times[1] / times[0])
    return best[0], best[1], ratios


def baseline_ratio(tree: str, rounds: int = 3) -> list[tuple[float, float]]:
    """(other tree, this tree) base ns per robot-step, alternating, ``rounds`` times."""
    import subprocess
    import sys

    code = (
        "import math,time\n"
        "from kinetrack import make_scenario, simulate_run\n"
        "sc = make_scenario(); simulate_run(sc, replicate=99); best = math.inf\n"
        "for r in range(40):\n"
        "    t = time.perf_counter(); simulate_run(sc, replicate=r % 5)\n"
        "    best = min(best, time.perf_counter() - t)\n"
        "print(best / (sc.n_robots * sc.n_steps) * 1e9)\n"
    )
    here = str(Path(__file__).resolve().parent.parent / "src")
    pairs = []
    for _ in range(rounds):
        times = []
        for src in (str(Path(tree) / "src"), here):
            done = subprocess.run(
                [sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": src},
                capture_output=True, text=True, check=True,
            )  # fmt: skip
            times.append(float(done.stdout))
        pairs.append((times[0], times[1]))
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer steps for large N")
    parser.add_argument("--baseline", help="another source tree to time the base against")
    args = parser.parse_args()
    budget = 2e6 if args.quick else 2e7  # robot-steps per timed run

    rows = []
    sizes = (10, 100, 1000, 10000, 100000, 1000000)
    for label, n in [("base", 40)] + [("density", n) for n in sizes]:
        side = 100.0 * math.sqrt(n / 40)
        steps = int(min(2000, max(100, budget // n)))
        sc = make_scenario(n_robots=n, arena_side=side, duration=round(steps * 0.1, 10))
        ns = ns_per_robot_step(sc, args.repeats if n < 1000000 else 1)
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
    for big in (100000, 1000000):
        print(f"N={big} / N=1000 per robot-step, rows above: {by_n[big] / by_n[1000]:.2f}x")
    small, big, ratios = large_ratio(budget)
    median = sorted(ratios)[len(ratios) // 2]
    print(
        f"N=1000000 / N=1000 timed in turn: best {big:.1f} / {small:.1f} ns; rounds "
        f"{', '.join(f'{r:.2f}x' for r in ratios)}; median {median:.2f}x (target <= 1.5x): "
        f"{'met' if median <= 1.5 else 'NOT met'}"
    )

    option_base, options = option_rows(args.repeats)
    print(f"\n{'option (base condition)':<26} {'ns/robot-step':>14} {'x base':>7}")
    print(f"{'base (timed with them)':<26} {option_base:>14.1f} {1:>6.2f}x")
    for label, ns, cost in options:
        target = 2.0 if "map" in label else 1.5  # maps: the caves-and-buildings issue's 2x
        verdict = "ok" if cost <= target else f"over {target:g}x"
        print(f"{label:<26} {ns:>14.1f} {cost:>6.2f}x  {verdict}")
    if args.baseline:
        print(f"\nbase before ({args.baseline}) / after (this tree), alternating:")
        for before, after in baseline_ratio(args.baseline):
            print(f"  {before:.1f} / {after:.1f} ns per robot-step: after = {after / before:.3f}x")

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
