"""Figures. Each function takes tidy data (and precomputed fits) plus an optional ``ax``,
draws, and computes nothing. Colours are the Okabe-Ito palette and the cividis colormap,
both safe for colour-blind readers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.fonttype"] = "none"  # SVG text stays text: smaller, searchable, faster

import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from kinetrack.config import PROTOCOLS  # noqa: E402
from kinetrack.outputs import atomic_file  # noqa: E402

OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
PROTOCOL_COLOURS = dict(zip(PROTOCOLS, ("#0072B2", "#CC79A7", "#D55E00", "#009E73"), strict=True))
CMAP = "cividis"
LAMBDA = r"coverage $\Lambda = N\pi r_c^2/A$"
STALENESS = r"staleness $\mathcal{X} = v_t\,\overline{\mathrm{AoI}}/d_{\max}$"
ERROR = r"normalized error $\hat e$"


def _axes(ax, size=(5.5, 4.0)):
    if ax is None:
        _, ax = plt.subplots(figsize=size, constrained_layout=True)
    return ax


def save(fig, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg``; return both paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    save_figure_file(fig, paths[0], dpi=130)
    save_figure_file(fig, paths[1])
    plt.close(fig)
    return paths


def save_figure_file(fig, path: Path, **options) -> Path:
    """``fig.savefig`` through :func:`kinetrack.outputs.atomic_file` (format from the
    suffix): never half a file, never through a link."""
    with atomic_file(Path(path)) as handle:
        fig.savefig(handle, format=Path(path).suffix.lstrip(".").lower(), **options)
    return Path(path)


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
    """Error vs Lambda coloured by X, the fitted logistic, the quantile band
    (``band_label``) and the bootstrap interval of the inflection (and the paper's band,
    dashed)."""
    ax = _axes(ax)
    shade_band(ax, band, f"{band_label} of the fitted drop", "#56B4E9", 0.18)
    shade_band(ax, interval, "95% interval of the inflection", "#E69F00", 0.35)
    if paper_band is not None:
        for edge in paper_band:
            ax.axvline(edge, color="k", ls="--", lw=0.8)
        ax.plot([], [], "k--", lw=0.8, label=f"paper band [{paper_band[0]}, {paper_band[1]}]")
    points = ax.scatter(
        means["coverage"], means["error"], c=means["staleness"], cmap=CMAP, s=14, edgecolor="none"
    )
    ax.plot(curve["coverage"], curve["error"], color="#D55E00", lw=1.8, label="logistic fit")
    ax.axvline(midpoint, color="#D55E00", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel(LAMBDA)
    ax.set_ylabel(ERROR)
    ax.figure.colorbar(points, ax=ax, label=r"$\mathcal{X}$")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("Access limit under mixed variation")
    return ax


def regime_map(
    means: pd.DataFrame,
    band: tuple[float, float] | None = None,
    ax=None,
    title: str = "Access-staleness regime map",
    vmax: float | None = None,
):
    """Conditions in (Lambda, X), coloured by error; optional access band."""
    ax = _axes(ax)
    if band is not None:
        shade_band(ax, band, "access band", "#999999", 0.25)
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
    ax.set_xlabel(LAMBDA)
    ax.set_ylabel(STALENESS)
    ax.figure.colorbar(points, ax=ax, label=r"$\hat e$")
    if band is not None:
        ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title)
    return ax


FEATURE_LABELS = {
    "X": r"$\mathcal{X}$",
    "Lambda": r"$\Lambda$",
    "Lambda, X": r"$(\Lambda, \mathcal{X})$",
}


def predictive_bars(comparison: pd.DataFrame, title: str, axes=None):
    """Ours vs paper bars of RMSE, MAE and R^2 per feature set (a comparison table)."""
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.4), constrained_layout=True)
    for ax, quantity in zip(axes, ("RMSE", "MAE", "R^2"), strict=True):
        part = comparison[comparison["quantity"] == quantity]
        x = np.arange(len(part))
        ax.bar(x - 0.2, part["ours"], 0.4, color=OKABE_ITO[0], label="kinetrack")
        ax.bar(x + 0.2, part["paper"], 0.4, color=OKABE_ITO[1], label="paper")
        ax.set_xticks(x, [FEATURE_LABELS.get(r, r) for r in part["row"]])
        ax.set_title(quantity.replace("R^2", r"$R^2$"))
        ax.axhline(0, color="k", lw=0.6)
    axes[0].legend(fontsize=7)
    axes[0].figure.suptitle(title)
    return axes


def error_vs_coverage(means_by_policy: dict[str, pd.DataFrame], ax=None):
    """Error vs Lambda for several motion policies."""
    ax = _axes(ax)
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
    ax.set_xlabel(LAMBDA)
    ax.set_ylabel(ERROR)
    ax.legend(fontsize=8)
    ax.set_title("(A) error vs coverage")
    return ax


def staleness_response(
    points: pd.DataFrame,
    curves: pd.DataFrame,
    scores: dict[str, float],
    ax=None,
    title: str = "Staleness response",
):
    """Run-level (X, error) with each fitted family, CV RMSE in the legend."""
    ax = _axes(ax, (6, 4.2))
    ax.scatter(
        points["staleness"],
        points["error"],
        s=4,
        color="#999999",
        alpha=0.35,
        edgecolor="none",
        label="runs",
    )
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
    for colour, style, (family, part) in zip(
        OKABE_ITO, styles, curves.groupby("family", sort=False), strict=False
    ):
        ax.plot(
            part["staleness"],
            part["error"],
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
    """Error (with its standard error) against column ``x``, one line per protocol."""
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
    ax = _axes(ax)
    protocol_lines(ax, table, "target_speed")
    ax.axhline(e_inf, color="k", ls=":", label=rf"$\hat e_\infty = {e_inf:.4f}$")
    ax.set_xscale("log")
    ax.set_xlabel(r"target speed $v_t$ [m/s]")
    ax.set_ylabel(ERROR)
    ax.legend(fontsize=8)
    ax.set_title("Geometry limit")
    return ax


SWEEP_LABELS = {
    "n_robots": r"team size $N$",
    "arena_side": r"arena side $L$ [m]",
    "comm_radius": r"communication radius $r_c$ [m]",
    "target_speed": r"target speed $v_t$ [m/s]",
}


def sweep_panels(means: pd.DataFrame, axes=None):
    """none / pairwise / oracle error across each one-at-a-time sweep (``group`` column)."""
    groups = [g for g in dict.fromkeys(means["group"]) if g.startswith("sweep:")]
    if axes is None:
        fig, axes = plt.subplots(
            1, len(groups), figsize=(3.4 * len(groups), 3.3), constrained_layout=True, squeeze=False
        )
        axes = axes[0]
    for ax, group in zip(axes, groups, strict=True):
        parameter = group.split(":", 1)[1]
        part = means[means["group"] == group]
        protocol_lines(ax, part, parameter, marker_size=3)
        ax.set_xscale("log")
        values = sorted(part[parameter].unique())
        ax.set_xticks(values, [f"{v:g}" for v in values])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(SWEEP_LABELS.get(parameter, parameter))
        ax.set_ylabel(ERROR)
    axes[0].legend(fontsize=7)
    return axes


def encounter_rates(check: pd.DataFrame, ax=None):
    """Measured vs predicted pair encounter rate (finite-box lemma), with y = x."""
    ax = _axes(ax, (4.6, 4.2))
    points = ax.scatter(
        check["pair_rate_predicted"],
        check["pair_encounter_rate"],
        s=12,
        c=np.log10(check["coverage"]),
        cmap=CMAP,
        edgecolor="none",
    )
    ax.figure.colorbar(points, ax=ax, label=r"$\log_{10}\Lambda$")
    lo = float(np.nanmin(check["pair_rate_predicted"])) * 0.8
    hi = float(np.nanmax(check["pair_rate_predicted"])) * 1.2
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="measured = predicted")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"predicted $c\,\lambda_{enc} = c\,8 v_r r_c/(\pi A)$ [1/s]")
    ax.set_ylabel(r"measured pair encounter rate [1/s]")
    ax.legend(fontsize=8)
    ax.set_title("Encounter lemma")
    return ax


def mark_design(ax, coverage: float, staleness: float, label: str):
    """Mark one design on a regime map."""
    ax.scatter(
        [coverage],
        [staleness],
        marker="*",
        s=260,
        color="#D55E00",
        edgecolor="k",
        zorder=5,
        label=label,
    )
    ax.legend(fontsize=8, loc="upper right")
    return ax
