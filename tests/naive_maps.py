"""Plain-numpy reference of docs/model.md section 16 (maps) for :mod:`naive`.

Written independently of the compiled traversal: a segment's first wall is found by
clipping it against every occupied cell near it (Liang-Barsky), not by stepping from cell
to cell; the longest free distance by brute force over the extreme free cells of each
row. The draw plan and the documented rules (reflection at the first face, a 1e-9 cell
nudge, 8 reflections a step, candidates skipped when out of sight) are followed from the
docs.
"""

from __future__ import annotations

import math

import numpy as np

BOUNCES = 8
NUDGE = 1e-9  # cells


def sample_free(grid, rng, count):
    """Uniform over the free area: a free cell (row-major order), then a point in it."""
    rows, cols = np.nonzero(~grid.occupied)
    pick = rng.integers(0, rows.size, count)
    offset = rng.random((count, 2))
    points = np.column_stack([cols[pick] + offset[:, 0], rows[pick] + offset[:, 1]])
    return points * grid.resolution


def next_visible(grid, way, first, p):
    """The first candidate waypoint from ``first`` on in clear sight of ``p`` (all are,
    without a map), or -1."""
    for index in range(first, len(way)):
        if grid is None or clear(grid.occupied, grid.resolution, p, way[index]):
            return index
    return -1


def _clip(occupied, resolution, p0, p1):
    """Entry fraction t and entry face of every occupied cell the segment passes through
    with positive length (face 0: through x, 1: through y, 2: a corner)."""
    lo = np.minimum(p0, p1)
    hi = np.maximum(p0, p1)
    rows, cols = occupied.shape
    c0, c1 = max(int(lo[0] // resolution) - 1, 0), min(int(hi[0] // resolution) + 2, cols)
    r0, r1 = max(int(lo[1] // resolution) - 1, 0), min(int(hi[1] // resolution) + 2, rows)
    block = occupied[r0:r1, c0:c1]
    rr, cc = np.nonzero(block)
    if rr.size == 0:
        return np.zeros(0), np.zeros(0, dtype=int)
    boxes_lo = np.column_stack([cc + c0, rr + r0]) * resolution
    boxes_hi = boxes_lo + resolution
    d = p1 - p0
    enter = np.zeros((rr.size, 2))
    leave = np.ones((rr.size, 2))
    for axis in (0, 1):
        if d[axis] == 0.0:
            inside = (boxes_lo[:, axis] <= p0[axis]) & (p0[axis] < boxes_hi[:, axis])
            enter[:, axis] = np.where(inside, -np.inf, np.inf)
            leave[:, axis] = np.where(inside, np.inf, -np.inf)
            continue
        a = (boxes_lo[:, axis] - p0[axis]) / d[axis]
        b = (boxes_hi[:, axis] - p0[axis]) / d[axis]
        enter[:, axis] = np.minimum(a, b)
        leave[:, axis] = np.maximum(a, b)
    t_in = np.maximum(np.maximum(enter[:, 0], enter[:, 1]), 0.0)
    t_out = np.minimum(np.minimum(leave[:, 0], leave[:, 1]), 1.0)
    hit = t_out > t_in
    face = np.where(enter[:, 0] > enter[:, 1], 0, np.where(enter[:, 1] > enter[:, 0], 1, 2))
    return t_in[hit], face[hit]


def clear(occupied, resolution, p0, p1) -> bool:
    """Whether the segment crosses no occupied cell."""
    rows, cols = occupied.shape
    for p in (p0, p1):  # the end cells count, as the docs say
        r = min(max(int(math.floor(p[1] / resolution)), 0), rows - 1)
        c = min(max(int(math.floor(p[0] / resolution)), 0), cols - 1)
        if occupied[r, c]:
            return False
    return _clip(occupied, resolution, np.asarray(p0, float), np.asarray(p1, float))[0].size == 0


def bounce(grid, side, p0, p1, heading):
    """Reflect the straight way from p0 to p1 off the first occupied face (docs)."""
    occupied, resolution = grid.occupied, grid.resolution
    p0, p1, h = np.array(p0, float), np.array(p1, float), heading
    for _ in range(BOUNCES):
        t, face = _clip(occupied, resolution, p0, p1)
        if t.size == 0:
            return p1, h
        first = int(np.argmin(t))
        hit = p0 + t[first] * (p1 - p0)
        rest = p1 - hit
        kind = face[first]
        if kind in (0, 2):
            line = round(hit[0] / resolution) * resolution
            hit[0] = line - NUDGE * resolution * np.sign(p1[0] - p0[0])
            rest[0], h = -rest[0], math.pi - h
        if kind in (1, 2):
            line = round(hit[1] / resolution) * resolution
            hit[1] = line - NUDGE * resolution * np.sign(p1[1] - p0[1])
            rest[1], h = -rest[1], -h
        p0, p1 = hit, np.clip(hit + rest, 0.0, side)
    return p0, h


def sight_matrix(occupied, resolution, pos, close):
    """(N, N) booleans: the pairs of ``close`` that see each other."""
    seen = np.zeros_like(close)
    for i, j in zip(*np.nonzero(np.triu(close)), strict=True):
        seen[i, j] = seen[j, i] = clear(occupied, resolution, pos[i], pos[j])
    return seen


def longest_free_distance(occupied, resolution):
    """d_max on a map: the farthest corners of free cells (the first and last free cell
    of each row hold every candidate), by brute force."""
    corners = []
    for row in range(occupied.shape[0]):
        free = np.flatnonzero(~occupied[row])
        for col in {int(free[0]), int(free[-1])} if free.size else ():
            corners += [(col + dx, row + dy) for dx in (0, 1) for dy in (0, 1)]
    points = np.array(corners, dtype=float)
    gaps = points[:, None, :] - points[None, :, :]
    return float(np.sqrt((gaps**2).sum(-1)).max()) * resolution


def free_space(grid) -> dict[str, float]:
    """``d_max`` and ``area`` of a map's free space (nothing without a map)."""
    if grid is None:
        return {}
    area = float((~grid.occupied).sum()) * grid.resolution**2
    return {"d_max": longest_free_distance(grid.occupied, grid.resolution), "area": area}
