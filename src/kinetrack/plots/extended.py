"""Figures of the studies beyond the paper. Like :mod:`kinetrack.plots`, each takes tidy
data and an optional ``ax`` and computes nothing."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kinetrack.plots.style import (
    BARS_BOOTSTRAP_95,
    BARS_SE,
    CMAP,
    OKABE_ITO,
    axes,
    bars_legend,
    label,
    plain_log_ticks,
    ticks_for,
    value_label,
)


def _finish(
    ax, xlabel: str, ylabel: str, title: str, logx: bool = False, logy: bool = False, bars=None
):
    """Scales, labels, legend (titled with what its bars are) and title: the common end
    of these figures."""
    if logx:
        ax.set_xscale("log")
        plain_log_ticks(ax.xaxis)
    if logy:
        ax.set_yscale("log")
        plain_log_ticks(ax.yaxis)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    bars_legend(ax, bars)
    ax.set_title(title)
    return ax


def lines_by(
    table: pd.DataFrame,
    x: str,
    y: str,
    hue: str,
    yerr: str | None = None,
    ax=None,
    logx: bool = False,
    xlabel: str | None = None,
    ylabel: str | None = None,
    title: str = "",
    logy: bool = False,
    bars: str = BARS_SE,
):
    """One line of ``y`` against ``x`` per value of ``hue`` (error bars from ``yerr``,
    described by ``bars``: a standard error unless said otherwise). Legend entries name
    the value in words and symbols (``N = 20``)."""
    ax = axes(ax)
    for colour, (value, part) in zip(OKABE_ITO * 4, table.groupby(hue, sort=True), strict=False):
        part = part.sort_values(x)
        ax.errorbar(
            part[x],
            part[y],
            yerr=part[yerr] if yerr else None,
            marker="o",
            ms=3.5,
            lw=1.3,
            capsize=2,
            color=colour,
            label=value_label(hue, value),
        )
    _finish(ax, xlabel or label(x), ylabel or label(y), title, logx, logy, bars if yerr else None)
    ticks_for(ax.xaxis, table[x].unique(), logx)
    return ax


def prediction_scatter(
    table: pd.DataFrame,
    predicted: str,
    measured: str,
    colour: str | None = None,
    ax=None,
    log: bool = True,
    xlabel: str | None = None,
    ylabel: str | None = None,
    title: str = "",
):
    """Measured against predicted, with the line measured = predicted."""
    ax = axes(ax, (4.8, 4.2))
    points = ax.scatter(
        table[predicted],
        table[measured],
        c=table[colour] if colour else OKABE_ITO[0],
        cmap=CMAP if colour else None,
        s=16,
        edgecolor="none",
    )
    if colour:
        ax.figure.colorbar(points, ax=ax, label=label(colour))
    values = np.concatenate([table[predicted].to_numpy(float), table[measured].to_numpy(float)])
    values = values[np.isfinite(values) & (values > 0 if log else True)]
    lo, hi = float(values.min()), float(values.max())
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="measured = predicted")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            plain_log_ticks(axis)
    return _finish(ax, xlabel or label(predicted), ylabel or label(measured), title)


def paired_effects(
    effects: pd.DataFrame,
    x: str,
    hue: str,
    ax=None,
    logx: bool = True,
    xlabel: str | None = None,
    ylabel: str = "difference in error (treatment - control)",
    title: str = "",
):
    """Paired differences with their 95% bootstrap intervals against ``x``, one line per
    ``hue``; the zero line marks no effect."""
    ax = axes(ax)
    for colour, (value, part) in zip(OKABE_ITO * 4, effects.groupby(hue, sort=True), strict=False):
        part = part.sort_values(x)
        err = np.vstack([part["difference"] - part["lower"], part["upper"] - part["difference"]])
        ax.errorbar(
            part[x],
            part["difference"],
            yerr=err,
            marker="o",
            ms=3.5,
            capsize=3,
            color=colour,
            label=value_label(hue, value),
        )
    ax.axhline(0, color="k", lw=0.8)
    _finish(ax, xlabel or label(x), ylabel, title, logx, bars=BARS_BOOTSTRAP_95)
    ticks_for(ax.xaxis, effects[x].unique(), logx)
    return ax


def holds_grid(table: pd.DataFrame, ax=None, title: str = "Paper's conclusions by reading"):
    """A reading x conclusion grid: filled where the conclusion holds."""
    grid = table.pivot(index="conclusion", columns="reading", values="holds")
    grid = grid.reindex(index=list(dict.fromkeys(table["conclusion"])))
    grid = grid[list(dict.fromkeys(table["reading"]))]
    ax = axes(ax, (1.6 + 1.2 * grid.shape[1], 0.9 + 0.45 * grid.shape[0]))
    ax.imshow(grid.to_numpy(float), cmap="cividis", vmin=0, vmax=1, aspect="auto")
    for (row, col), value in np.ndenumerate(grid.to_numpy()):
        ax.text(
            col,
            row,
            "holds" if value else "no",
            ha="center",
            va="center",
            fontsize=7,
            color="k" if value else "w",
        )
    ax.set_xticks(range(grid.shape[1]), grid.columns, fontsize=8)
    ax.set_yticks(range(grid.shape[0]), grid.index, fontsize=7)
    ax.set_title(title, fontsize=9)
    return ax


def working_share(effect: pd.DataFrame, ax=None, title: str = ""):
    """Measured working share (``alive_fraction`` ± SE, points, per team size) against
    the failure rate, and its expectation (``alive_expected``, a line through the
    rates measured): :func:`kinetrack.analysis.failures.failure_effect`'s table."""
    ax = axes(ax)
    theory = effect.drop_duplicates("failure_rate").sort_values("failure_rate")
    ax.plot(
        theory["failure_rate"], theory["alive_expected"], color="#000000", lw=1.0, ls="--",
        label=r"expected: mean of $e^{-\lambda_f t}$ over the window", zorder=1,
    )  # fmt: skip
    for colour, (n, part) in zip(OKABE_ITO, effect.groupby("n_robots", sort=True), strict=False):
        ax.errorbar(
            part["failure_rate"], part["alive_fraction"], yerr=part["alive_fraction_se"],
            ls="none", marker="o", ms=3.5, capsize=2, color=colour,
            label=value_label("n_robots", n),
        )  # fmt: skip
    _finish(ax, label("failure_rate"), label("alive_fraction"), title, False, False, BARS_SE)
    ticks_for(ax.xaxis, effect["failure_rate"].unique(), False)
    ax.set_ylim(0.0, 1.05)
    return ax
