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


@njit(cache=True, error_model="numpy", inline="always")
def traversal_start(x0, y0, dx, dy, col, row, resolution):
    """Where a grid traversal of the segment from ``(x0, y0)`` along ``(dx, dy)`` [m],
    starting in cell ``(row, col)``, begins: the cell steps ``(step_col, step_row)``, the
    fraction of the segment at which it crosses the next vertical and horizontal grid
    lines, and the fractions between successive lines (inf along an axis it does not
    move in): ``(step_col, step_row, t_max_x, t_delta_x, t_max_y, t_delta_y)``."""
    t_max_x = math.inf
    t_delta_x = math.inf
    t_max_y = math.inf
    t_delta_y = math.inf
    if dx != 0.0:
        t_max_x = ((col + (1 if dx > 0 else 0)) * resolution - x0) / dx
        t_delta_x = resolution / abs(dx)
    if dy != 0.0:
        t_max_y = ((row + (1 if dy > 0 else 0)) * resolution - y0) / dy
        t_delta_y = resolution / abs(dy)
    return 1 if dx > 0 else -1, 1 if dy > 0 else -1, t_max_x, t_delta_x, t_max_y, t_delta_y


FACE_NONE = -1  # the segment starts in an occupied cell
FACE_X = 0  # entered through a vertical face (a step in x)
FACE_Y = 1  # through a horizontal face
FACE_CORNER = 2  # through a corner (both at once)


@njit(cache=True, error_model="numpy")
def first_block(occupied, resolution, x0, y0, x1, y1):
    """Where the segment from ``(x0, y0)`` to ``(x1, y1)`` [m] first enters an occupied
    cell: ``(t, face, boundary_x, boundary_y)`` with ``t`` in [0, 1] the fraction of the
    segment, ``face`` one of ``FACE_*`` and the grid line(s) crossed [m]; ``t = -1`` when
    the segment is clear (its end cells included; points on the map's far edges belong to
    the edge cells).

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
        return 0.0, FACE_NONE, x0, y0
    if col == end_col and row == end_row:  # most steps and many links stay in one cell
        return -1.0, FACE_NONE, x1, y1
    dx = x1 - x0
    dy = y1 - y0
    step_col, step_row, t_max_x, t_delta_x, t_max_y, t_delta_y = traversal_start(
        x0, y0, dx, dy, col, row, resolution
    )
    for _ in range(abs(end_col - col) + abs(end_row - row) + 1):
        if col == end_col and row == end_row:
            break
        t = min(t_max_x, t_max_y)
        if t > 1.0:
            break
        line_x = (col + (1 if dx > 0 else 0)) * resolution
        line_y = (row + (1 if dy > 0 else 0)) * resolution
        if t_max_x < t_max_y:
            face = FACE_X
            col += step_col
            t_max_x += t_delta_x
        elif t_max_y < t_max_x:
            face = FACE_Y
            row += step_row
            t_max_y += t_delta_y
        else:
            face = FACE_CORNER
            col += step_col
            row += step_row
            t_max_x += t_delta_x
            t_max_y += t_delta_y
        if col < 0 or col >= cols or row < 0 or row >= rows:
            break
        if occupied[row, col]:
            return t, face, line_x, line_y
    return -1.0, FACE_NONE, x1, y1


@njit(cache=True, error_model="numpy")
def segment_clear(occupied, resolution, x0, y0, x1, y1):
    """Whether the segment from ``(x0, y0)`` to ``(x1, y1)`` [m] crosses no occupied
    cell, its end cells included (:func:`first_block`)."""
    return first_block(occupied, resolution, x0, y0, x1, y1)[0] < 0.0


@njit(cache=True, error_model="numpy", inline="always")
def surely_clear(clearance, resolution, x0, y0, x1, y1):
    """Whether the segment is clear because it is shorter than the clearance of its start
    cell (:attr:`kinetrack.maps.OccupancyMap.clearance`): a test that never errs when it
    says yes, and lets :func:`segment_clear` decide otherwise."""
    rows, cols = clearance.shape
    radius = clearance[_cell(y0, resolution, rows), _cell(x0, resolution, cols)]
    dx = x1 - x0
    dy = y1 - y0
    return dx * dx + dy * dy < radius * radius


BOUNCES = 8  # reflections off obstacles within one step before a mover stops short
_BACK = 1e-9  # how far inside its free cell a reflected mover is put, in cells


@njit(cache=True, error_model="numpy")
def bounce(occupied, resolution, side, x0, y0, x1, y1, heading):
    """A mover going in a straight line from free ``(x0, y0)`` to ``(x1, y1)`` [m] that
    reflects off occupied cells as off the arena walls: at the face it meets, the rest of
    its step is mirrored (a vertical face flips ``v_x``, ``h -> pi - h``; a horizontal
    one ``v_y``, ``h -> -h``; a corner both). After ``BOUNCES`` reflections in one step it
    stops at the last face. It never ends in an occupied cell, and never crosses one, so
    it stays in the free region it started in. Returns ``(x, y, heading)``.
    """
    h = heading
    for _ in range(BOUNCES):
        t, face, line_x, line_y = first_block(occupied, resolution, x0, y0, x1, y1)
        if t < 0.0:
            return x1, y1, h
        px = x0 + t * (x1 - x0)
        py = y0 + t * (y1 - y0)
        rx = x1 - px
        ry = y1 - py
        if face == FACE_X or face == FACE_CORNER:
            px = line_x - (_BACK * resolution if x1 > x0 else -_BACK * resolution)
            rx = -rx
            h = math.pi - h
        if face == FACE_Y or face == FACE_CORNER:
            py = line_y - (_BACK * resolution if y1 > y0 else -_BACK * resolution)
            ry = -ry
            h = -h
        x0, y0 = px, py
        x1 = min(max(px + rx, 0.0), side)
        y1 = min(max(py + ry, 0.0), side)
    return x0, y0, h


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
