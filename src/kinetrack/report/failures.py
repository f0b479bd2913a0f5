"""Report section of the ``failures`` study (``reproduce --extended``): what robots that
fail cost a team, and the spares that buy its error back."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from kinetrack.analysis.failures import failure_effect, spares_needed
from kinetrack.plots import ERROR
from kinetrack.plots.extended import lines_by, working_share
from kinetrack.report.render import Report, Section, save_figure, save_table


def failures_section(report: Report, runs: pd.DataFrame, partial: str | None = None) -> None:
    """Error and working share against team size and failure rate, and the spares."""
    section = Section("Robot failures: what lost robots cost, and the spares", partial=partial)
    effect = failure_effect(runs)
    spares = spares_needed(effect)
    for name, caption, table in (
        ("failure_effect", "Error, AoI and working share per team size and failure rate", effect),
        ("failure_spares", "Team size that keeps the failure-free error, per rate", spares),
    ):
        save_table(report, section, name, table)
        section.tables.append((caption, table))
    failing = effect[effect["failure_rate"] > 0.0]
    gap = failing["alive_fraction"] - failing["alive_expected"]
    worst = failing.loc[gap.abs().idxmax()]
    spread = gap.std(ddof=1) / len(gap) ** 0.5 if len(gap) > 1 else float("nan")
    section.text.append(
        "A failed robot stops for good and is not measured (docs/model.md, Robot failures). "
        "The measured working share follows its expectation, the survival exp(-lambda_f t) "
        f"averaged over the window: measured minus expected is {gap.mean():+.3f} ± "
        f"{spread:.3f} on average over the {len(gap)} conditions with failures (± one "
        f"standard error, conditions as samples); the largest gap is "
        f"{worst.alive_fraction:.3f} against {worst.alive_expected:.3f} (N = "
        f"{int(worst.n_robots)}, lambda_f = {worst.failure_rate:g}/s, {int(worst.runs)} runs)."
    )
    section.text.append(_spares_text(spares))
    section.text.append(
        "The paper's robots never fail: there is nothing of the paper's to compare."
    )
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    lines_by(
        effect, "n_robots", "error", "failure_rate", "error_se", axes[0], logx=True,
        ylabel=ERROR, title="Error against team size, by failure rate",
    )  # fmt: skip
    working_share(effect, axes[1], title="Working share against failure rate")
    fig.suptitle("Robot failures: error and the share of robots still working")
    save_figure(report, section, fig, "failures")
    report.sections.append(section)


def _spares_text(spares: pd.DataFrame) -> str:
    """The spares in a sentence per rate."""
    parts = []
    for rate, part in spares.groupby("failure_rate", sort=True):
        found = part[~part["beyond"]]
        items = [
            f"N = {int(row.n_robots)} needs {row.n_needed:.1f} ({int(row.spares):+d})"
            for row in found.itertuples()
        ]
        beyond = part[part["beyond"]]
        if len(beyond):
            items.append(
                "beyond the sizes measured for N = "
                + ", ".join(str(int(n)) for n in beyond["n_robots"])
            )
        parts.append(f"At lambda_f = {rate:g}/s, " + "; ".join(items))
    return (
        "Spares that keep the error of a team that never fails (team size interpolated in log N "
        "between the sizes measured, never beyond them). " + ". ".join(parts) + "."
    )
