"""Figures. Each function takes tidy data (and precomputed fits) plus an optional ``ax``,
draws, and computes nothing. The rules every figure follows (labels, fits, bars, ticks,
titles, quick marks) live in :mod:`kinetrack.plots.style`."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from kinetrack.config import PROTOCOLS
from kinetrack.plots.style import (
    BARS_SE,
    CMAP,
    ERROR_DOMAIN,
    OKABE_ITO,
    PNG_DPI,
    axes,
    bars_legend,
    draw_fit,
    label,
    plain_log_ticks,
    save,
    save_figure_file,
    ticks_for,
    value_ticks,
)
from kinetrack.theory import GEOMETRY_STALENESS

PROTOCOL_COLOURS = dict(zip(PROTOCOLS, ("#0072B2", "#CC79A7", "#D55E00", "#009E73"), strict=True))
LAMBDA = label("coverage")
STALENESS = r"staleness $\mathcal{X} = v_t\,\overline{\mathrm{AoI}}/d_{\max}$"
ERROR = label("error")


def shade_band(
    ax,
    band: tuple[float, float],
    label: str,
    colour: str = "#999999",
    alpha: float = 0.25,
    vertical: bool = True,
) -> None:
    if vertical:
        ax.axvspan(*band, color=colour, alpha=alpha, lw=0, label=label)
    else:
        ax.axhspan(*band, color=colour, alpha=alpha, lw=0, label=label)


def access_transition(
    means: pd.DataFrame,
    curve: pd.DataFrame,
    band: tuple[float, float],
    interval: tuple[float, float],
    midpoint: float,
    paper_band: tuple[float, float] | None = None,
    band_label: str = "25-75%",
    ax=None,
):
    """Error vs Lambda coloured by X, the fitted logistic (over the data's Lambda and
    inside [0, 1] only), the quantile band (``band_label``) and the bootstrap interval of
    the inflection (and the paper's band, dashed)."""
    ax = axes(ax)
    shade_band(ax, band, f"{band_label} of the fitted drop", "#56B4E9", 0.18)
    shade_band(ax, interval, "95% bootstrap interval of the inflection", "#E69F00", 0.35)
    if paper_band is not None:
        for edge in paper_band:
            ax.axvline(edge, color="k", ls="--", lw=0.8)
        ax.plot([], [], "k--", lw=0.8, label=f"paper band [{paper_band[0]}, {paper_band[1]}]")
    points = ax.scatter(
        means["coverage"],
        means["error"],
        c=means["staleness"],
        cmap=CMAP,
        s=14,
        edgecolor="none",
        label="condition means",
    )
    data_range = (float(means["coverage"].min()), float(means["coverage"].max()))
    draw_fit(
        ax,
        curve["coverage"],
        curve["error"],
        data_range,
        ERROR_DOMAIN,
        color="#D55E00",
        lw=1.8,
        label="logistic fit",
    )
    ax.axvline(midpoint, color="#D55E00", lw=0.8, ls=":")
    ax.set_xscale("log")
    plain_log_ticks(ax.xaxis)
    ax.set_xlabel(LAMBDA)
    ax.set_ylabel(ERROR)
    ax.figure.colorbar(points, ax=ax, label=label("staleness"))
    bars_legend(ax, loc="upper right")
    ax.set_title("Access limit: error against coverage, logistic fit")
    return ax


REGION_LABELS = ("access-limited", "staleness-limited", "geometry-limited")


def regime_map(
    means: pd.DataFrame,
    band: tuple[float, float] | None = None,
    ax=None,
    title: str = "Access-staleness regime map",
    vmax: float | None = None,
    band_label: str = "access band (95% interval of the inflection)",
    xlabel: str = LAMBDA,
):
    """Conditions in (Lambda, X), coloured by error, with the geometry line X = 1. Given
    the access ``band`` (its upper edge is where access stops binding), the band is
    shaded and the three regions are named: access-limited left of it, then
    staleness-limited below X = 1 and geometry-limited above."""
    ax = axes(ax)
    if band is not None:
        shade_band(ax, band, band_label, "#999999", 0.25)
    points = ax.scatter(
        means["coverage"],
        means["staleness"],
        c=means["error"],
        cmap=CMAP,
        s=18,
        edgecolor="none",
        vmin=0,
        vmax=vmax,
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    low, high = ax.get_ylim()
    ax.set_ylim(min(low, GEOMETRY_STALENESS / 2), max(high, GEOMETRY_STALENESS * 2))
    ax.axhline(
        GEOMETRY_STALENESS,
        color="k",
        lw=0.9,
        ls="--",
        label=rf"geometry line $\mathcal{{X}} = {GEOMETRY_STALENESS:g}$",
    )
    if band is not None:
        _name_regions(ax, band)
    for axis in (ax.xaxis, ax.yaxis):
        plain_log_ticks(axis)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(STALENESS)
    ax.figure.colorbar(points, ax=ax, label=label("error"))
    _legend_below(ax)
    ax.set_title(title)
    return ax


def _legend_below(ax):
    """A regime map's legend under its axes, where it hides no region or point."""
    from matplotlib.transforms import ScaledTranslation

    below_labels = ScaledTranslation(0, -0.5, ax.figure.dpi_scale_trans)  # inches
    return ax.legend(
        fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncols=2, frameon=False,
        bbox_transform=ax.transAxes + below_labels,
    )  # fmt: skip


def _name_regions(ax, band: tuple[float, float]) -> None:
    """The three regions' names, placed inside the axes' current limits."""
    (x_low, x_high), (y_low, y_high) = ax.get_xlim(), ax.get_ylim()
    style = {
        "fontsize": 9,
        "fontweight": "bold",
        "color": "#333333",
        "ha": "center",
        "va": "center",
        "zorder": 4,
        "bbox": {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.7},
    }
    right = np.sqrt(max(band[1], x_low) * x_high)
    if band[0] > x_low:
        ax.text(
            np.sqrt(x_low * band[0]),
            y_low**0.3 * y_high**0.7,
            REGION_LABELS[0],
            rotation=90,
            **style,
        )
    if band[1] < x_high:
        ax.text(right, np.sqrt(y_low * GEOMETRY_STALENESS), REGION_LABELS[1], **style)
        ax.text(right, np.sqrt(GEOMETRY_STALENESS * y_high), REGION_LABELS[2], **style)


FEATURE_LABELS = {
    "X": r"$\mathcal{X}$",
    "Lambda": r"$\Lambda$",
    "Lambda, X": r"$(\Lambda, \mathcal{X})$",
}


def predictive_bars(comparison: pd.DataFrame, title: str, axes=None):
    """Ours vs paper bars of RMSE, MAE and R^2 per feature set (a comparison table); the
    bars are the fold-averaged scores, not intervals."""
    if axes is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 3, figsize=(10, 3.4), constrained_layout=True)
    for ax, quantity in zip(axes, ("RMSE", "MAE", "R^2"), strict=True):
        part = comparison[comparison["quantity"] == quantity]
        x = np.arange(len(part))
        ax.bar(x - 0.2, part["ours"], 0.4, color=OKABE_ITO[0], label="kinetrack")
        ax.bar(x + 0.2, part["paper"], 0.4, color=OKABE_ITO[1], label="paper")
        ax.set_xticks(x, [FEATURE_LABELS.get(r, r) for r in part["row"]])
        ax.set_title(quantity.replace("R^2", r"$R^2$"))
        ax.axhline(0, color="k", lw=0.6)
    axes[0].legend(fontsize=7, title="bars: scores (no intervals)", title_fontsize=7)
    if title:
        axes[0].figure.suptitle(title)
    return axes


def error_vs_coverage(means_by_policy: dict[str, pd.DataFrame], ax=None):
    """Error vs Lambda for several motion policies (condition means)."""
    ax = axes(ax)
    for colour, (policy, means) in zip(OKABE_ITO, means_by_policy.items(), strict=False):
        ax.scatter(
            means["coverage"],
            means["error"],
            s=12,
            color=colour,
            alpha=0.7,
            edgecolor="none",
            label=policy,
        )
    ax.set_xscale("log")
    plain_log_ticks(ax.xaxis)
    ax.set_xlabel(LAMBDA)
    ax.set_ylabel(ERROR)
    ax.legend(fontsize=8, title="condition means", title_fontsize=7)
    ax.set_title("(A) error against coverage, by motion")
    return ax


def staleness_response(
    points: pd.DataFrame,
    curves: pd.DataFrame,
    scores: dict[str, float],
    ax=None,
    title: str = "Staleness response",
):
    """Run-level (X, error) with each fitted family, CV RMSE in the legend. A curve is
    drawn over the runs' X only and inside the error's domain [0, 1]; the runs set the
    axis limits."""
    ax = axes(ax, (6, 4.2))
    ax.scatter(
        points["staleness"],
        points["error"],
        s=4,
        color="#999999",
        alpha=0.35,
        edgecolor="none",
        label="runs",
    )
    data_range = (float(points["staleness"].min()), float(points["staleness"].max()))
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
    for colour, style, (family, part) in zip(
        OKABE_ITO, styles, curves.groupby("family", sort=False), strict=False
    ):
        draw_fit(
            ax,
            part["staleness"],
            part["error"],
            data_range,
            ERROR_DOMAIN,
            color=colour,
            ls=style,
            lw=1.6,
            label=f"{family} (CV RMSE {scores[family]:.3f})",
        )
    ax.set_xlabel(STALENESS)
    ax.set_ylabel(ERROR)
    ax.legend(fontsize=7)
    ax.set_title(title)
    return ax


def protocol_lines(ax, means: pd.DataFrame, x: str, marker_size: float = 4):
    """Error (bars: its standard error) against column ``x``, one line per protocol."""
    for protocol, rows in means.groupby("protocol"):
        rows = rows.sort_values(x)
        ax.errorbar(
            rows[x],
            rows["error"],
            yerr=rows.get("error_se"),
            marker="o",
            ms=marker_size,
            capsize=2,
            color=PROTOCOL_COLOURS.get(protocol),
            label=protocol,
        )
    return ax


def geometry_saturation(table: pd.DataFrame, e_inf: float, ax=None):
    """Error vs target speed per protocol, with the e_inf reference."""
    ax = axes(ax)
    protocol_lines(ax, table, "target_speed")
    ax.axhline(e_inf, color="k", ls=":", label=rf"$\hat e_\infty = {e_inf:.4f}$")
    ax.set_xscale("log")
    value_ticks(ax.xaxis, table["target_speed"])
    ax.set_xlabel(label("target_speed"))
    ax.set_ylabel(ERROR)
    bars_legend(ax, BARS_SE, fontsize=8)
    ax.set_title(r"Geometry limit: error toward $\hat e_\infty$ as the target speeds up")
    return ax


def sweep_panels(means: pd.DataFrame, axes=None):
    """none / pairwise / oracle error across each one-at-a-time sweep (``group`` column)."""
    groups = [g for g in dict.fromkeys(means["group"]) if g.startswith("sweep:")]
    if axes is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(
            1, len(groups), figsize=(3.4 * len(groups), 3.3), constrained_layout=True, squeeze=False
        )
        axes = axes[0]
    for ax, group in zip(axes, groups, strict=True):
        parameter = group.split(":", 1)[1]
        part = means[means["group"] == group]
        protocol_lines(ax, part, parameter, marker_size=3)
        ax.set_xscale("log")
        ticks_for(ax.xaxis, part[parameter].unique(), log=True)
        ax.set_xlabel(label(parameter))
        ax.set_ylabel(ERROR)
    bars_legend(axes[0], BARS_SE)
    return axes


def encounter_rates(check: pd.DataFrame, ax=None):
    """Measured vs predicted pair encounter rate (finite-box lemma), with y = x."""
    ax = axes(ax, (4.6, 4.2))
    points = ax.scatter(
        check["pair_rate_predicted"],
        check["pair_encounter_rate"],
        s=12,
        c=np.log10(check["coverage"]),
        cmap=CMAP,
        edgecolor="none",
        label="condition means",
    )
    ax.figure.colorbar(points, ax=ax, label=label("log10_coverage"))
    lo = float(np.nanmin(check["pair_rate_predicted"])) * 0.8
    hi = float(np.nanmax(check["pair_rate_predicted"])) * 1.2
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="measured = predicted")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"predicted $c\,\lambda_{enc} = c\,8 v_r r_c/(\pi A)$ [1/s]")
    ax.set_ylabel(r"measured pair encounter rate [1/s]")
    ax.legend(fontsize=8)
    ax.set_title("Encounter lemma: measured against predicted rate")
    return ax


def mark_design(ax, coverage: float, staleness: float, label: str):
    """Mark one design at (Lambda, X) on a regime map. A design outside the map's view is
    drawn hollow at the nearest edge, with a note beside it of where it lies and "(off the
    map)" in the legend: the view is not stretched to reach it (which would crush the map
    into a corner)."""
    (x_low, x_high), (y_low, y_high) = ax.get_xlim(), ax.get_ylim()

    def within(value: float, low: float, high: float) -> float:
        return min(max(value, low), high) if math.isfinite(value) else low

    x, y = within(coverage, x_low, x_high), within(staleness, y_low, y_high)
    inside = (x, y) == (coverage, staleness)
    if not inside:
        label += " (off the map)"
        right, top = x >= x_high, y >= y_high  # write toward the map's inside
        ax.annotate(
            rf"off the map: $\Lambda$ = {coverage:.2g}, $\mathcal{{X}}$ = {staleness:.2g}",
            (x, y), xytext=(-10 if right else 10, -10 if top else 10),
            textcoords="offset points", ha="right" if right else "left",
            va="top" if top else "bottom", fontsize=7, color="#D55E00",
        )  # fmt: skip
    ax.scatter(
        [x],
        [y],
        marker="*",
        s=260,
        color="#D55E00" if inside else "none",
        edgecolor="k" if inside else "#D55E00",
        linewidths=1.0 if inside else 1.8,
        zorder=5,
        clip_on=False,
        label=label,
    )
    ax.set_xlim(x_low, x_high)
    ax.set_ylim(y_low, y_high)
    _legend_below(ax)
    return ax
