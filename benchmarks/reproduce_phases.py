"""Where the seconds of a ``reproduce`` go: the wall-clock phases of one run from an empty
store, from the start of the process (interpreter and imports, the parent's own imports
and checks while its workers start, each study, what is left of the report after the last
study, the documents).

Run with ``python benchmarks/reproduce_phases.py [--quick] [--extended] [--baseline DIR]``;
``--baseline DIR`` times another source tree (``DIR/src``, the same environment) first,
for a before/after profile measured in one run. A tree whose report runs after its studies
(before the report's jobs) shows that as one phase.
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

from _common import warm_cache

PROBE = r"""
import sys, time


def timed(label, function):
    def wrapper(*args, **kwargs):
        start = time.time()
        result = function(*args, **kwargs)
        marks.append((label(args, result), start - T0, time.time() - T0))
        return result
    return wrapper


if __name__ == "__main__":  # only here: spawned workers import this file too
    T0 = float(sys.argv[1])
    try:
        import kinetrack.pipelines as P
    except ImportError:  # an older tree: reproduce lives in the report module
        import kinetrack.report as P

    def install():
        import kinetrack.studies.runner as runner
        import kinetrack.report as R

        runner.run_study = timed(
            lambda a, r: f"study {a[0].name} ({len(r)} runs)", runner.run_study
        )
        if hasattr(P, "run_study"):
            P.run_study = runner.run_study
        if hasattr(runner, "run_studies"):  # studies that share their simulations
            runner.run_studies = timed(
                lambda a, r: "studies " + " + ".join(s.name for s in a[0])
                + f" ({sum(map(len, r))} runs)",
                runner.run_studies,
            )
        if hasattr(R, "write_report"):  # the report's jobs run beside the studies
            import kinetrack.report.schedule as S
            S.ReportJobs.finish = timed(
                lambda a, r: "the report's last jobs", S.ReportJobs.finish
            )
            R.write_report = timed(lambda a, r: "report.md and report.html", R.write_report)
            if hasattr(P, "write_report"):
                P.write_report = R.write_report
        else:
            P.build_report = timed(lambda a, r: "analyses and figures, after the studies",
                                   P.build_report)

    IMPORTS = "the parent's imports and checks (workers start)"
    marks = [("start-up: interpreter and imports", 0.0, time.time() - T0)]
    if hasattr(P, "_reproduce") and not hasattr(P, "run_study"):
        # a tree that starts its workers before it imports the runner and the report:
        # wrap them there, so that this probe does not import them any earlier
        inner = P._reproduce

        def staged(*args, **kwargs):
            begun = time.time() - T0
            install()
            import kinetrack.studies.runner as runner

            name = "run_studies" if hasattr(runner, "run_studies") else "run_study"
            studies = getattr(runner, name)

            def run_first(*a, **k):
                if not any(mark[0] == IMPORTS for mark in marks):  # the first study
                    marks.append((IMPORTS, begun, time.time() - T0))
                return studies(*a, **k)

            setattr(runner, name, run_first)
            return inner(*args, **kwargs)

        P._reproduce = staged
    else:
        install()
    flags = {f: True for f in ("quick", "extended") if f"--{f}" in sys.argv}
    P.reproduce(sys.argv[2], progress=False, **flags)
    marks.append(("the whole process, to the end of reproduce", 0.0, time.time() - T0))
    width = max(len(label) for label, _, _ in marks)
    for label, start, end in marks:
        print(f"{label:{width}s} {start:6.2f} -> {end:6.2f}  {end - start:6.2f} s")
"""


def phases(tree: str | None, quick: bool, extended: bool) -> str:
    """The phase table of one ``reproduce`` from an empty store (``tree``: another tree)."""
    folder = Path(tempfile.mkdtemp(prefix="kinetrack-phases-"))
    env = {**os.environ, **({"PYTHONPATH": str(Path(tree) / "src")} if tree else {})}
    try:
        probe = folder / "probe.py"
        probe.write_text(PROBE)
        flags = ["--quick"] * quick + ["--extended"] * extended
        command = [sys.executable, str(probe), repr(time.time()), str(folder / "report")]
        done = subprocess.run(
            command + flags, check=True, capture_output=True, text=True, env=env, cwd=folder
        )  # fmt: skip
        return done.stdout
    finally:
        shutil.rmtree(folder)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--extended", action="store_true")
    parser.add_argument("--baseline", help="another source tree to profile first")
    args = parser.parse_args()
    warm_cache()
    if args.baseline:
        env = {**os.environ, "PYTHONPATH": str(Path(args.baseline) / "src")}
        subprocess.run(
            [sys.executable, "-c", "from kinetrack import make_scenario, simulate_run\n"
             "simulate_run(make_scenario(duration=1.0))"],
            check=True, capture_output=True, env=env,
        )  # fmt: skip
        print(f"\nbaseline {args.baseline}:")
        print(phases(args.baseline, args.quick, args.extended))
    print("this tree:")
    print(phases(None, args.quick, args.extended))


if __name__ == "__main__":
    main()
