"""Figures of inverse design: one answer's curve, and a frontier (draw only)."""

from __future__ import annotations

import matplotlib.ticker
import numpy as np
import pandas as pd

from kinetrack.plots.style import BARS_90, OKABE_ITO, axes, label, plain_number, value_ticks

Z_TWO_SIDED_90 = 1.6448536269514722


def design_curve(simulations: pd.DataFrame, result, ax=None, title: str | None = None):
    """The statistic of every value tried (mean error with its 90% interval, or the
    quantile), the fitted curve over the values it used (never beyond them), the target
    line and the answer with its interval. ``simulations`` is
    :attr:`~kinetrack.design.search.DesignResult.simulations` as a table."""
    ax = axes(ax)
    table = simulations.sort_values("value")
    mean = result.quantile is None
    statistic = "mean error (90% interval)" if mean else f"{result.quantile:.0%} quantile of error"
    spread = Z_TWO_SIDED_90 * table["error_se"] if mean else None
    ax.errorbar(
        table["value"], table["statistic"], yerr=spread, fmt="o", ms=4, color=OKABE_ITO[0],
        ecolor="#7FA9CF", capsize=2, label=f"{statistic}, runs as marker labels",
    )  # fmt: skip
    for row in table.itertuples():
        ax.annotate(f"{row.runs}", (row.value, row.statistic), textcoords="offset points",
                    xytext=(4, 4), fontsize=6, color="#555555")  # fmt: skip
    fitted = table.dropna(subset=["fitted"])
    if len(fitted) >= 2:
        grid = np.geomspace(fitted["value"].min(), fitted["value"].max(), 60)
        low, high = np.log(fitted["value"].to_numpy()), np.log(fitted["fitted"].to_numpy())
        slope = (high[-1] - high[0]) / (low[-1] - low[0]) if low[-1] != low[0] else 0.0
        curve = np.exp(high[0] + slope * (np.log(grid) - low[0]))
        ax.plot(grid, curve, color=OKABE_ITO[3], lw=1.6, label="monotone fit (values it used)")
    ax.axhline(result.target_error, color="k", ls="--", lw=0.9, label="target")
    if result.confirmed_value is not None:
        if result.interval is not None:
            ax.axvspan(*result.interval, color=OKABE_ITO[1], alpha=0.25, lw=0,
                       label="90% interval of the answer")  # fmt: skip
        ax.axvline(result.confirmed_value, color=OKABE_ITO[1], lw=1.4,
                   label=f"answer {result.confirmed_value:g}")  # fmt: skip
    ax.set_xscale("log")
    plain = matplotlib.ticker.FuncFormatter(plain_number)
    ax.xaxis.set_major_formatter(plain)
    ax.xaxis.set_minor_formatter(plain)
    ax.tick_params(axis="x", which="minor", labelsize=7)
    ax.set_xlabel(label(result.parameter))
    ax.set_ylabel(label("error"))
    ax.legend(fontsize=7, loc="upper right")
    criterion = "mean error" if mean else f"{result.quantile:.0%} of runs"
    words = label(result.parameter)
    ax.set_title(title or f"Inverse design: {words} for {criterion} ≤ {result.target_error:g}")
    return ax


def frontier(table: pd.DataFrame, over: str, ax=None):
    """The answer for each value of ``over`` with its 90% interval (``table`` from
    :func:`~kinetrack.design.inverse.frontier_table`); a value with no answer is marked
    at the bottom."""
    ax = axes(ax)
    found = table.dropna(subset=["answer"])
    below = (found["answer"] - found["low"]).clip(lower=0)
    above = (found["high"] - found["answer"]).clip(lower=0)
    ax.plot(found[over], found["answer"], ":", color="#999999", lw=1.0,
            label="answers joined for the eye (not a fit)")  # fmt: skip
    ax.errorbar(
        found[over], found["answer"], yerr=[below.fillna(0), above.fillna(0)], fmt="o",
        color=OKABE_ITO[0], capsize=3, label="answer (90% interval)",
    )  # fmt: skip
    missing = table[table["answer"].isna()]
    if len(missing):
        ax.plot(
            missing[over],
            np.zeros(len(missing)),
            "x",
            color=OKABE_ITO[3],
            transform=ax.get_xaxis_transform(),
            label="no value reaches the target",
        )
    parameter = table["parameter"].iloc[0]
    target = table["target_error"].iloc[0]
    quantile = table["quantile"].iloc[0]
    criterion = "mean error" if pd.isna(quantile) else f"{quantile:.0%} of runs"
    ax.set_xlabel(label(over))
    ax.set_ylabel(f"{label(parameter)} needed")
    ax.set_title(f"Design frontier: {label(parameter)} for {criterion} ≤ {target:g}")
    if len(table) <= 8:
        value_ticks(ax.xaxis, table[over])
    ax.legend(fontsize=7, title=BARS_90, title_fontsize=7)
    return ax
