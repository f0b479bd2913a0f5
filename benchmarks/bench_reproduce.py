"""``kinetrack reproduce`` wall time: every study and analysis from an empty store, and the
analysis and figures alone on a complete one.

Run with ``python benchmarks/bench_reproduce.py [--quick] [--extended]``: ``--extended``
times ``reproduce --extended`` beside the default in the same run. ``--baseline DIR``
times another source tree (``DIR/src``, the same environment) case by case in alternating
rounds with this one (``--rounds``, default 2), for before/after ratios measured in one
run, over every case: full, ``--quick``, ``--extended``, ``--quick --extended``, and the
analysis and figures of a complete store (``reproduce`` again on the full run's store).
Beside each wall time it prints the CPU time of the process and its workers (user +
system) and that over the cores: no schedule of the same work on this machine ends sooner.

Targets on the 2-core machine, against the e29cbc2 tree with ``--baseline``: the full
reproduce at most 0.6x the baseline's; ``--quick`` under 10 s; ``--extended`` under 90 s;
``--quick --extended`` under 25 s; analysis and figures on a complete store under 6 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from _common import kinetrack_exe, warm_cache
from kinetrack.studies.executors import default_workers as cores

TARGETS = {  # (quick, extended) -> target wall time [s]
    (False, False): 180,
    (True, False): 10,
    (False, True): 90,
    (True, True): 25,
}
ANALYSIS_TARGET = 6.0  # [s], reproduce on a complete store (analysis and figures only)
BASELINE_RATIO = 0.6  # the full reproduce against the e29cbc2 tree


def _children_cpu() -> float:
    """CPU time [s] (user + system) of the finished child processes, their workers included."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(exe: Path, out: Path, quick: bool, extended: bool, tree: str | None) -> tuple[float, float]:
    """Wall and CPU time [s] of one ``reproduce`` into ``out`` (``tree``: another source
    tree)."""
    command = [str(exe), "reproduce", "--out", str(out), "--quiet"]
    command += ["--quick"] * quick + ["--extended"] * extended
    env = {**os.environ, **({"PYTHONPATH": str(Path(tree) / "src")} if tree else {})}
    cpu, start = _children_cpu(), time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=env)
    return time.perf_counter() - start, _children_cpu() - cpu


def time_case(
    exe: Path, quick: bool, extended: bool, tree: str | None = None
) -> tuple[float, float]:
    """Wall and CPU time [s] of one reproduce from an empty store."""
    folder = Path(tempfile.mkdtemp(prefix="kinetrack-reproduce-"))
    try:
        return run(exe, folder / "report", quick, extended, tree)
    finally:
        shutil.rmtree(folder)


def time_analysis(exe: Path, tree: str | None = None) -> tuple[float, float]:
    """Wall and CPU time [s] of ``reproduce`` on a complete store: analysis and figures."""
    folder = Path(tempfile.mkdtemp(prefix="kinetrack-analysis-"))
    try:
        run(exe, folder / "report", False, False, tree)
        return run(exe, folder / "report", False, False, tree)
    finally:
        shutil.rmtree(folder)


def warm(tree: str | None) -> None:
    """Compile (or load) each tree's kernels before timing it."""
    env = {**os.environ, **({"PYTHONPATH": str(Path(tree) / "src")} if tree else {})}
    exe = kinetrack_exe()
    subprocess.run(
        [str(exe), "run", "--replicates", "1", "--duration", "1"],
        check=True, capture_output=True, env=env,
    )  # fmt: skip
    if tree is None:
        warm_cache()


def _or_none(timed, tree):
    """A timing, or None where that tree cannot run the case (a tree before
    ``--extended`` existed)."""
    try:
        return timed(tree)
    except subprocess.CalledProcessError:
        return None


def compare(baseline: str, rounds: int, only: list[str] | None = None) -> None:
    """Every case (or those whose label starts with one of ``only``), this tree and
    ``baseline`` in turn, ``rounds`` times."""
    exe = kinetrack_exe()
    warm(baseline)
    warm(None)
    cases = [
        ("reproduce", lambda tree: time_case(exe, False, False, tree)),
        ("reproduce --quick", lambda tree: time_case(exe, True, False, tree)),
        ("reproduce --extended", lambda tree: time_case(exe, False, True, tree)),
        ("reproduce --quick --extended", lambda tree: time_case(exe, True, True, tree)),
        ("analysis on a complete store", lambda tree: time_analysis(exe, tree)),
    ]
    print(f"\nbaseline {baseline} against this tree, {rounds} alternating rounds per case")
    print(f"(cpu: this tree's processes, user + system; floor: cpu over {cores()} cores)")
    print(
        f"{'case':<30} {'baseline [s]':>13} {'this [s]':>9} {'ratio':>7} {'cpu [s]':>8} "
        f"{'floor [s]':>9} {'target':>16}"
    )
    for label, timed in cases:
        if only and not any(label == name for name in only):
            continue
        pairs = []
        for _ in range(rounds):
            before = _or_none(timed, baseline)
            after = timed(None)
            pairs.append((before, after))
        after = statistics.median(p[1][0] for p in pairs)
        cpu = statistics.median(p[1][1] for p in pairs)
        if any(p[0] is None for p in pairs):
            before_text, ratio, ratio_text = "n/a", None, "    n/a"
        else:
            before = statistics.median(p[0][0] for p in pairs)
            ratio = statistics.median(p[1][0] / p[0][0] for p in pairs)
            before_text, ratio_text = f"{before:.1f}", f"{ratio:>6.2f}x"
        target, met = _target(label, after, ratio)
        print(
            f"{label:<30} {before_text:>13} {after:>9.1f} {ratio_text} {cpu:>8.1f} "
            f"{cpu / cores():>9.1f} {target:>16} {'met' if met else 'NOT met'}",
            flush=True,
        )


def _target(label: str, after: float, ratio: float | None) -> tuple[str, bool]:
    if label == "reproduce":
        return f"<= {BASELINE_RATIO}x", ratio is not None and ratio <= BASELINE_RATIO
    if label.startswith("analysis"):
        return f"< {ANALYSIS_TARGET:g} s", after < ANALYSIS_TARGET
    quick, extended = "--quick" in label, "--extended" in label
    return f"< {TARGETS[(quick, extended)]} s", after < TARGETS[(quick, extended)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--extended", action="store_true")
    parser.add_argument("--baseline", help="another source tree to time case by case")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument(
        "--case", action="append", help="with --baseline: only this case (repeatable)"
    )
    args = parser.parse_args()
    if args.baseline:
        compare(args.baseline, args.rounds, args.case)
        return
    exe = kinetrack_exe()
    warm_cache()
    cases = [False, True] if args.extended else [False]
    print(f"\n{'command':<34} {'wall [s]':>9} {'cpu [s]':>8} {'floor [s]':>9} {'target [s]':>11}")
    for extended in cases:
        wall, cpu = time_case(exe, args.quick, extended)
        label = "reproduce" + " --quick" * args.quick + " --extended" * extended
        target = TARGETS[(args.quick, extended)]
        print(
            f"{label:<34} {wall:>9.1f} {cpu:>8.1f} {cpu / cores():>9.1f} {target:>11} "
            f"{'met' if wall <= target else 'NOT met'}"
        )


if __name__ == "__main__":
    main()
