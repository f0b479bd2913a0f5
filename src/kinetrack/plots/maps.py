"""Figures of maps: a floor plan under robots, and a floor plan beside or inside a
regime map. They take the grid (``occupied`` (rows, cols) booleans, row 0 at ``y = 0``,
and its cell side [m]) and draw; they compute nothing."""

from __future__ import annotations

import numpy as np

from kinetrack.plots.style import axes

WALL_COLOUR = "#4d4d4d"


def floor_plan(occupied: np.ndarray, resolution: float, ax=None, title: str | None = None):
    """Occupied cells in dark grey, free space white, in metres (0 to the map's extent)."""
    ax = axes(ax, (4.0, 4.0))
    rows, cols = occupied.shape
    image = np.where(occupied[..., None], _rgb(WALL_COLOUR), 1.0)
    ax.imshow(
        image,
        origin="lower",
        extent=(0.0, cols * resolution, 0.0, rows * resolution),
        interpolation="nearest",
        zorder=0,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title is not None:
        ax.set_title(title, fontsize=9)
    return ax


def floor_inset(ax, occupied: np.ndarray, resolution: float, label: str = "map"):
    """A small floor plan in the lower-left corner of ``ax`` (a regime map), so that a
    design's point is read with the layout it was tried on."""
    inset = ax.inset_axes((0.02, 0.02, 0.28, 0.28))
    floor_plan(occupied, resolution, ax=inset)
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_xlabel("")
    inset.set_ylabel("")
    inset.set_title(label, fontsize=7, pad=2)
    return inset


def _rgb(colour: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.array(to_rgb(colour))
