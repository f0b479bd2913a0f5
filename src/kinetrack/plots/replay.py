"""Figures of a replay of logged tracks: the team over time (draws only)."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from kinetrack.plots.style import OKABE_ITO, label


def replay_series(
    series: pd.DataFrame,
    window_start: float,
    axes=None,
    target_pauses: Sequence[tuple[float, float]] = (),
):
    """The team's AoI [s], error [d_max] and informed share, and the share of robots
    present, against replay time ``t`` [s], on three stacked axes; the metric window
    (from ``window_start`` [s]) is shaded, and each of ``target_pauses`` (``(from, to)``
    [s]: where the target's own log pauses and its position is interpolated) hatched.
    ``series`` has columns ``t, aoi, error, informed_fraction, present_fraction`` (a gap
    where nobody is present)."""
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, figsize=(6, 5.5), sharex=True, constrained_layout=True)
    ax_aoi, ax_share, ax_present = axes
    t = series["t"]
    ax_aoi.plot(t, series["aoi"], color=OKABE_ITO[0], lw=1.0)
    ax_aoi.set_ylabel("team AoI [s]")
    ax_share.plot(t, series["error"], color=OKABE_ITO[3], lw=1.0, label=label("error"))
    ax_share.plot(t, series["informed_fraction"], color=OKABE_ITO[2], lw=1.0, label="informed")
    ax_share.set_ylim(0, 1.02)
    ax_share.set_ylabel("share")
    ax_share.legend(fontsize=7, loc="upper right")
    ax_present.fill_between(t, series["present_fraction"], color=OKABE_ITO[5], alpha=0.6, lw=0)
    ax_present.set_ylim(0, 1.02)
    ax_present.set_ylabel("share present")
    ax_present.set_xlabel("replay time t [s]")
    for ax in axes:
        ax.axvspan(window_start, float(t.iloc[-1]), color="#999999", alpha=0.15, lw=0)
    ax_aoi.text(
        window_start, 1.0, " metric window", transform=ax_aoi.get_xaxis_transform(),
        va="top", fontsize=7, color="#555555",
    )  # fmt: skip
    for start, end in target_pauses:
        for ax in axes:
            ax.axvspan(
                start, end, facecolor="none", edgecolor="#bbbbbb", hatch="//", lw=0, zorder=0
            )
    if target_pauses:
        start, _ = target_pauses[0]
        ax_aoi.text(
            start, 0.02, " target's log pauses: interpolated",
            transform=ax_aoi.get_xaxis_transform(), va="bottom", fontsize=7, color="#555555",
        )  # fmt: skip
    return axes
