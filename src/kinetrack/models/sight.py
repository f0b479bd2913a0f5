"""Line of sight on an occupancy grid (issue: caves and buildings).

An exact grid traversal (Amanatides and Woo, 1987) visits, in order, every cell that a
segment passes through, so a segment is clear exactly when none of those cells is
occupied. Grid: ``occupied`` (rows, cols) booleans, row 0 along ``y = 0``, column 0
along ``x = 0``, square cells of ``resolution`` metres.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _cell(value, resolution, count):
    index = int(math.floor(value / resolution))
    return min(max(index, 0), count - 1)


@njit(cache=True, error_model="numpy")
def segment_clear(occupied, resolution, x0, y0, x1, y1):
    """Whether the segment from ``(x0, y0)`` to ``(x1, y1)`` [m] crosses no occupied
    cell (its end cells included). Points on the map's edge belong to the edge cells.

    The traversal steps from cell to cell across the nearer of the next vertical and
    horizontal grid lines; where the segment passes exactly through a grid corner it
    steps across both lines, and the two cells beside the corner are not visited (a
    segment through a corner touches them at one point only).
    """
    rows, cols = occupied.shape
    col = _cell(x0, resolution, cols)
    row = _cell(y0, resolution, rows)
    end_col = _cell(x1, resolution, cols)
    end_row = _cell(y1, resolution, rows)
    if occupied[row, col]:
        return False
    dx = x1 - x0
    dy = y1 - y0
    step_col = 1 if dx > 0 else -1
    step_row = 1 if dy > 0 else -1
    inf = math.inf
    if dx != 0.0:
        next_x = (col + (1 if dx > 0 else 0)) * resolution
        t_max_x = (next_x - x0) / dx
        t_delta_x = resolution / abs(dx)
    else:
        t_max_x = inf
        t_delta_x = inf
    if dy != 0.0:
        next_y = (row + (1 if dy > 0 else 0)) * resolution
        t_max_y = (next_y - y0) / dy
        t_delta_y = resolution / abs(dy)
    else:
        t_max_y = inf
        t_delta_y = inf
    limit = abs(end_col - col) + abs(end_row - row)
    for _ in range(limit + 1):
        if col == end_col and row == end_row:
            return True
        if t_max_x < t_max_y:
            if t_max_x > 1.0:
                return True
            col += step_col
            t_max_x += t_delta_x
        elif t_max_y < t_max_x:
            if t_max_y > 1.0:
                return True
            row += step_row
            t_max_y += t_delta_y
        else:  # through a corner
            if t_max_x > 1.0:
                return True
            col += step_col
            row += step_row
            t_max_x += t_delta_x
            t_max_y += t_delta_y
        if col < 0 or col >= cols or row < 0 or row >= rows:
            return True
        if occupied[row, col]:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _segments_clear(occupied, resolution, starts, ends, out):
    for s in range(starts.shape[0]):
        out[s] = segment_clear(
            occupied, resolution, starts[s, 0], starts[s, 1], ends[s, 0], ends[s, 1]
        )


def segments_clear(occupied, resolution: float, starts, ends) -> np.ndarray:
    """:func:`segment_clear` for many segments: ``starts``, ``ends`` (S, 2) [m]."""
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    ends = np.ascontiguousarray(ends, dtype=np.float64)
    out = np.empty(starts.shape[0], dtype=np.bool_)
    _segments_clear(
        np.ascontiguousarray(occupied, dtype=np.bool_), float(resolution), starts, ends, out
    )
    return out
