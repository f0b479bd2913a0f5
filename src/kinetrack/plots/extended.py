"""Figures of the studies beyond the paper. Like :mod:`kinetrack.plots`, each takes tidy
data and an optional ``ax`` and computes nothing."""

from __future__ import annotations

import matplotlib.ticker
import numpy as np
import pandas as pd

from kinetrack.plots import CMAP, OKABE_ITO, _axes


def _finish(ax, xlabel: str, ylabel: str, title: str, logx: bool = False, logy: bool = False):
    """Scales, labels, legend and title: the common end of these figures."""
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)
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
    hue_label: str | None = None,
    logy: bool = False,
):
    """One line of ``y`` against ``x`` per value of ``hue`` (error bars from ``yerr``)."""
    ax = _axes(ax)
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
            label=f"{hue_label or hue} = {value}",
        )
    return _finish(ax, xlabel or x, ylabel or y, title, logx, logy)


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
    ax = _axes(ax, (4.8, 4.2))
    points = ax.scatter(
        table[predicted],
        table[measured],
        c=table[colour] if colour else OKABE_ITO[0],
        cmap=CMAP if colour else None,
        s=16,
        edgecolor="none",
    )
    if colour:
        ax.figure.colorbar(points, ax=ax, label=colour)
    values = np.concatenate([table[predicted].to_numpy(float), table[measured].to_numpy(float)])
    values = values[np.isfinite(values) & (values > 0 if log else True)]
    lo, hi = float(values.min()), float(values.max())
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="measured = predicted")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    return _finish(ax, xlabel or predicted, ylabel or measured, title)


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
    """Paired differences with their bootstrap intervals against ``x``, one line per
    ``hue``; the zero line marks no effect."""
    ax = _axes(ax)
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
            label=f"{hue} = {value}",
        )
    ax.axhline(0, color="k", lw=0.8)
    return _finish(ax, xlabel or x, ylabel, title, logx)


def holds_grid(table: pd.DataFrame, ax=None, title: str = "Paper's conclusions by reading"):
    """A reading x conclusion grid: filled where the conclusion holds."""
    grid = table.pivot(index="conclusion", columns="reading", values="holds")
    grid = grid.reindex(index=list(dict.fromkeys(table["conclusion"])))
    grid = grid[list(dict.fromkeys(table["reading"]))]
    ax = _axes(ax, (1.6 + 1.2 * grid.shape[1], 0.9 + 0.45 * grid.shape[0]))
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
