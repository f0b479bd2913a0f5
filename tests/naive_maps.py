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


# ------------------------------------------------------------------ rasterisation, routes
def grid_of(sc):
    """The scenario's map as the twin sees it: rectangles rasterised here (by clipping,
    :func:`rasterise`); a bundled or file map as loaded (its generation and file reading
    are checked elsewhere); None without a map."""
    from types import SimpleNamespace

    if sc.occupancy is None:
        return None
    if sc.obstacles:
        resolution = sc.map_resolution or sc.arena_side / 512  # the documented default
        occupied = rasterise(sc.obstacles, sc.arena_side, resolution)
        return SimpleNamespace(occupied=occupied, resolution=resolution)
    return sc.occupancy


def rasterise(obstacles, side: float, resolution: float) -> np.ndarray:
    """Occupied cells (rows, cols) of axis-aligned rectangles ``[x0, y0, x1, y1]``, by
    clipping each rectangle to each cell: a cell is occupied when its overlap with a
    rectangle has positive area (docs/model.md section 16, "Giving a map")."""
    count = int(round(side / resolution))
    low = np.arange(count) * resolution  # cell i spans (i h, (i + 1) h), on both axes
    high = np.arange(1, count + 1) * resolution
    occupied = np.zeros((count, count), dtype=bool)
    for x0, y0, x1, y1 in obstacles:
        across = np.minimum(high, x1) - np.maximum(low, x0)  # overlap per column
        up = np.minimum(high, y1) - np.maximum(low, y0)  # overlap per row
        occupied |= (up[:, None] > 0) & (across[None, :] > 0)
    return occupied


def regions(occupied: np.ndarray) -> np.ndarray:
    """4-connected free regions by breadth-first flood fill: labels from 1, 0 on walls."""
    from collections import deque

    labels = np.zeros(occupied.shape, dtype=int)
    rows, cols = occupied.shape
    label = 0
    for r0, c0 in zip(*np.nonzero(~occupied), strict=True):
        if labels[r0, c0]:
            continue
        label += 1
        labels[r0, c0] = label
        queue = deque([(r0, c0)])
        while queue:
            r, c = queue.popleft()
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols and not occupied[rr, cc]:
                    if not labels[rr, cc]:
                        labels[rr, cc] = label
                        queue.append((rr, cc))
    return labels


def route_distances(occupied: np.ndarray, goal: tuple[int, int], stop=None) -> np.ndarray:
    """Length in cells of a shortest route from every cell to ``goal`` (row, col) through
    cell centres with 8-neighbour moves (1 or sqrt 2), a diagonal only when both cells
    beside it are free (docs: "Routes"); inf where no route. Plain Dijkstra, which may
    ``stop`` once that cell's length is final."""
    import heapq

    rows, cols = occupied.shape
    distance = np.full(occupied.shape, np.inf)
    distance[goal] = 0.0
    heap = [(0.0, goal)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > distance[r, c]:
            continue
        if (r, c) == stop:
            break
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < rows and 0 <= cc < cols):
                    continue
                if occupied[rr, cc] or (dr and dc and (occupied[r, cc] or occupied[rr, c])):
                    continue
                step = math.sqrt(2.0) if dr and dc else 1.0
                if d + step < distance[rr, cc]:
                    distance[rr, cc] = d + step
                    heapq.heappush(heap, (d + step, (rr, cc)))
    return distance


def cell_of(point, resolution: float, shape) -> tuple[int, int]:
    rows, cols = shape
    r = min(max(int(math.floor(point[1] / resolution)), 0), rows - 1)
    c = min(max(int(math.floor(point[0] / resolution)), 0), cols - 1)
    return r, c


def _blocked(occupied, resolution, p0, p1) -> list[tuple[float, float]]:
    """The parts [t_in, t_out] of the segment inside occupied cells, merged, by clipping
    the segment against every occupied cell (Liang-Barsky)."""
    rows, cols = occupied.shape
    d = p1 - p0
    parts = []
    c0 = max(int(min(p0[0], p1[0]) // resolution) - 1, 0)  # only cells near the segment
    r0 = max(int(min(p0[1], p1[1]) // resolution) - 1, 0)
    c1 = min(int(max(p0[0], p1[0]) // resolution) + 2, cols)
    r1 = min(int(max(p0[1], p1[1]) // resolution) + 2, rows)
    near = np.nonzero(occupied[r0:r1, c0:c1])
    for r, c in zip(near[0] + r0, near[1] + c0, strict=True):
        lo, hi = np.array([c, r]) * resolution, np.array([c + 1, r + 1]) * resolution
        t_in, t_out = 0.0, 1.0
        for axis, index, count in ((0, c, cols), (1, r, rows)):
            if d[axis] == 0.0:  # along a line: the cells it lies in (the far edge: the last)
                along = min(max(int(math.floor(p0[axis] / resolution)), 0), count - 1)
                if along != index:
                    t_in, t_out = 1.0, 0.0
                continue
            a, b = (lo[axis] - p0[axis]) / d[axis], (hi[axis] - p0[axis]) / d[axis]
            t_in, t_out = max(t_in, min(a, b)), min(t_out, max(a, b))
        if t_out > t_in:
            parts.append((t_in, t_out))
    merged = []
    for t_in, t_out in sorted(parts):
        if merged and t_in <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], t_out))
        else:
            merged.append((t_in, t_out))
    return merged


STRETCH_NUDGE = 1e-7  # cells: a stretch ends this far before the wall it meets


def free_stretches(occupied, resolution, corners) -> list[list[np.ndarray]]:
    """The free stretches of the closed polyline ``corners`` (V, 2) [m] in cycle order,
    each a list of points (its start, the corners it turns, its end). A stretch ends a
    hair (``STRETCH_NUDGE`` cell) before the wall it meets and begins a hair after one;
    one that begins at the polyline's start begins there (docs: "Lawnmower")."""
    stretches, inside = [], False
    for v in range(len(corners) - 1):
        p0, p1 = np.asarray(corners[v], float), np.asarray(corners[v + 1], float)
        length = float(np.hypot(*(p1 - p0)))
        if length == 0.0:
            continue
        hair = STRETCH_NUDGE * resolution / length
        free_from = 0.0
        for t_in, t_out in _blocked(occupied, resolution, p0, p1) + [(math.inf, math.inf)]:
            if t_in > free_from:  # a free part [free_from, t_in)
                if not inside:
                    begin = free_from if free_from == 0.0 else min(free_from + hair, 1.0)
                    stretches.append([p0 + begin * (p1 - p0)])
                    inside = True
                if t_in <= 1.0:  # it ends at a wall
                    stretches[-1].append(p0 + max(t_in - hair, 0.0) * (p1 - p0))
                    inside = False
                else:  # free to the segment's end: the stretch goes on
                    stretches[-1].append(p1)
            elif inside and t_in <= 1.0:
                stretches[-1].append(p0.copy())
                inside = False
            free_from = max(free_from, t_out)
            if free_from >= 1.0:
                break
    return stretches


def mower_route(occupied, resolution, corners) -> tuple[list[np.ndarray], float]:
    """A lawnmower's route on a map from its closed cycle ``corners`` (first point =
    where it starts), by the documented rules: its free stretches in cycle order, those
    outside the free region of the first dropped, each joined to the next (the last to
    the first) from its end to its cell's centre, along a shortest route through cell
    centres, and from the last centre to the next start (two points of one cell joined
    directly). Returns the stretches' points and the route's length [m]; the joins' cell
    centres are left out, since which of several shortest routes is taken is not the
    model's to say, while their length is."""
    labels = regions(occupied)
    stretches = free_stretches(occupied, resolution, corners)
    region = labels[cell_of(stretches[0][0], resolution, occupied.shape)]
    kept = [s for s in stretches if labels[cell_of(s[0], resolution, occupied.shape)] == region]
    points = [point for stretch in kept for point in stretch]
    length = sum(float(np.hypot(*np.diff(np.array(stretch), axis=0).T).sum()) for stretch in kept)
    for stretch, following in zip(kept, kept[1:] + kept[:1], strict=True):
        end, start = stretch[-1], following[0]
        a, b = cell_of(end, resolution, occupied.shape), cell_of(start, resolution, occupied.shape)
        if a == b:
            length += float(np.hypot(*(start - end)))
            continue
        centre = lambda cell: (np.array(cell[::-1], float) + 0.5) * resolution  # noqa: E731
        steps = route_distances(occupied, b, stop=a)[a]
        length += float(np.hypot(*(centre(a) - end)))
        length += steps * resolution + float(np.hypot(*(start - centre(b))))
    return points, length
