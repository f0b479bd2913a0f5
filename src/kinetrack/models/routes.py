"""Ways through a map (docs/model.md section 16, "Motion on a map"): shortest grid routes,
the lawnmower's route with its blocked stretches skipped, and the rendezvous guide.

Routes run through cell centres of free cells with 8-neighbour moves; a diagonal move
needs both cells beside it free, so a route never cuts a wall's corner and a segment
from any point of a cell to the centre of the next cell on a route crosses no occupied
cell. Grid as in :mod:`kinetrack.models.sight`; cells are flat indices ``row * cols +
col``. Lengths in metres.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from kinetrack.codes import RobotMotionCode
from kinetrack.memory import require_memory
from kinetrack.models.sight import _cell, traversal_start

_SQRT2 = math.sqrt(2.0)
_NUDGE = 1e-7  # how far into its free cell a stretch's end is put, in cells


@njit(cache=True, error_model="numpy", inline="always")
def _centre(cell, cols, resolution):
    return ((cell % cols) + 0.5) * resolution, ((cell // cols) + 0.5) * resolution


@njit(cache=True, error_model="numpy")
def grid_route(occupied, start, goal, cost, parent):
    """The cells of a shortest 8-neighbour route from cell ``start`` to ``goal`` (A* with
    the octile distance, exact), start and goal included, or an empty array when the goal
    cannot be reached. ``cost`` (cells,) must hold inf and ``parent`` (cells,) anything;
    both are restored to inf where they were touched."""
    rows, cols = occupied.shape
    goal_row, goal_col = goal // cols, goal % cols
    touched = [start]
    cost[start] = 0.0
    heap = [(0.0, 0, start)]
    order = 1
    found = start == goal
    while heap and not found:
        _, _, cell = heapq.heappop(heap)
        if cell == goal:
            found = True
            break
        row, col = cell // cols, cell % cols
        for d_row in range(-1, 2):
            for d_col in range(-1, 2):
                if d_row == 0 and d_col == 0:
                    continue
                r, c = row + d_row, col + d_col
                if r < 0 or r >= rows or c < 0 or c >= cols or occupied[r, c]:
                    continue
                step = 1.0
                if d_row != 0 and d_col != 0:
                    if occupied[row, c] or occupied[r, col]:
                        continue  # no cutting of a corner
                    step = _SQRT2
                nxt = r * cols + c
                new = cost[cell] + step
                if new < cost[nxt]:
                    if cost[nxt] == math.inf:
                        touched.append(nxt)
                    cost[nxt] = new
                    parent[nxt] = cell
                    a, b = abs(goal_row - r), abs(goal_col - c)
                    guess = new + max(a, b) + (_SQRT2 - 1.0) * min(a, b)
                    heapq.heappush(heap, (guess, order, nxt))
                    order += 1
    length = 0
    if found:
        cell = goal
        length = 1
        while cell != start:
            cell = parent[cell]
            length += 1
    route = np.empty(length, dtype=np.int64)
    if found:
        cell = goal
        for index in range(length - 1, -1, -1):
            route[index] = cell
            if index > 0:
                cell = parent[cell]
    for cell in touched:
        cost[cell] = math.inf
    return route


@njit(cache=True, error_model="numpy")
def _crossings(occupied, resolution, x0, y0, x1, y1, ts, cells):
    """Every cell the segment passes through, in order (the traversal of
    :func:`~kinetrack.models.sight.first_block`): ``cells[i]`` entered at fraction
    ``ts[i]`` of the segment. Returns how many."""
    rows, cols = occupied.shape
    col = _cell(x0, resolution, cols)
    row = _cell(y0, resolution, rows)
    end_col = _cell(x1, resolution, cols)
    end_row = _cell(y1, resolution, rows)
    ts[0] = 0.0
    cells[0] = row * cols + col
    count = 1
    step_col, step_row, t_max_x, t_delta_x, t_max_y, t_delta_y = traversal_start(
        x0, y0, x1 - x0, y1 - y0, col, row, resolution
    )
    while not (col == end_col and row == end_row) and count < ts.shape[0]:
        t = min(t_max_x, t_max_y)
        if t > 1.0:
            break
        if t_max_x <= t_max_y:
            col += step_col
            t_max_x += t_delta_x
        if t_max_y <= t:
            row += step_row
            t_max_y += t_delta_y
        if col < 0 or col >= cols or row < 0 or row >= rows:
            break
        ts[count] = t
        cells[count] = row * cols + col
        count += 1
    return count


@njit(cache=True, error_model="numpy")
def _free_stretches(occupied, resolution, corners):
    """The free stretches of the closed polyline ``corners`` (V, 2) [m]: points (S, 2)
    with ``breaks`` (S,) true where a stretch begins (after a blocked part, or at the
    first point when it is free)."""
    rows, cols = occupied.shape
    flat = occupied.ravel()
    points = []
    breaks = []
    limit = 2 * (rows + cols) + 4
    ts = np.empty(limit)
    cells = np.empty(limit, dtype=np.int64)
    inside = False
    for v in range(corners.shape[0] - 1):
        x0, y0 = corners[v, 0], corners[v, 1]
        x1, y1 = corners[v + 1, 0], corners[v + 1, 1]
        length = math.hypot(x1 - x0, y1 - y0)
        if length == 0.0:
            continue
        nudge = _NUDGE * resolution / length
        count = _crossings(occupied, resolution, x0, y0, x1, y1, ts, cells)
        for index in range(count):
            free = not flat[cells[index]]
            t = ts[index]
            if free and not inside:  # a stretch begins
                t_in = t if index == 0 else min(t + nudge, 1.0)
                points.append((x0 + t_in * (x1 - x0), y0 + t_in * (y1 - y0)))
                breaks.append(True)
                inside = True
            elif not free and inside:  # it ends just before this cell
                t_out = max(t - nudge, 0.0)
                points.append((x0 + t_out * (x1 - x0), y0 + t_out * (y1 - y0)))
                breaks.append(False)
                inside = False
        if inside:
            points.append((x1, y1))
            breaks.append(False)
    out = np.empty((len(points), 2))
    starts = np.empty(len(points), dtype=np.bool_)
    for index in range(len(points)):
        out[index, 0], out[index, 1] = points[index]
        starts[index] = breaks[index]
    return out, starts


@njit(cache=True, error_model="numpy")
def mower_route(occupied, labels, resolution, corners, cost, parent):
    """The route of a lawnmower robot on a map, from its closed cycle ``corners`` (V, 2)
    [m] (first point = last = where it starts).

    The cycle's free stretches are kept in order, those outside the free region of the
    first one are dropped, and the end of each kept stretch is joined to the start of the
    next (cyclically) by a shortest grid route through cell centres
    (:func:`grid_route`); two points of one cell are joined directly. A cycle with no
    free stretch gives one point: the centre of the free cell nearest the start. Returns
    the route's points (M, 2), closed (last = first).
    """
    rows, cols = occupied.shape
    points, starts = _free_stretches(occupied, resolution, corners)
    if points.shape[0] == 0:
        free_rows, free_cols = np.nonzero(~occupied)
        x, y = corners[0, 0], corners[0, 1]
        best = 0
        for index in range(free_rows.shape[0]):
            cx = (free_cols[index] + 0.5) * resolution - x
            cy = (free_rows[index] + 0.5) * resolution - y
            bx = (free_cols[best] + 0.5) * resolution - x
            by = (free_rows[best] + 0.5) * resolution - y
            if cx * cx + cy * cy < bx * bx + by * by:
                best = index
        out = np.empty((1, 2))
        out[0, 0] = (free_cols[best] + 0.5) * resolution
        out[0, 1] = (free_rows[best] + 0.5) * resolution
        return out
    region = labels[_cell(points[0, 1], resolution, rows), _cell(points[0, 0], resolution, cols)]
    kept = []
    for index in range(points.shape[0]):
        x, y = points[index, 0], points[index, 1]
        here = labels[_cell(y, resolution, rows), _cell(x, resolution, cols)]
        if here != region:
            continue
        if starts[index] and len(kept) > 0:
            _join(occupied, resolution, kept, x, y, cost, parent)
        kept.append((x, y))
    _join(occupied, resolution, kept, kept[0][0], kept[0][1], cost, parent)
    kept.append(kept[0])
    out = np.empty((len(kept), 2))
    for index in range(len(kept)):
        out[index, 0], out[index, 1] = kept[index]
    return out


@njit(cache=True, error_model="numpy")
def _join(occupied, resolution, kept, x, y, cost, parent):
    """Append to ``kept`` the cell centres of a shortest route from its last point to
    ``(x, y)`` (nothing when both lie in one cell)."""
    rows, cols = occupied.shape
    last_x, last_y = kept[len(kept) - 1]
    start = _cell(last_y, resolution, rows) * cols + _cell(last_x, resolution, cols)
    goal = _cell(y, resolution, rows) * cols + _cell(x, resolution, cols)
    if start == goal:
        return
    for cell in grid_route(occupied, start, goal, cost, parent):
        kept.append(_centre(cell, cols, resolution))


def lawnmower_corners(axis, offset, forward, n_lanes, side, spacing, phase) -> np.ndarray:
    """The closed lawnmower cycle of one robot (docs/model.md section 2) as corner points
    (V, 2) [m], rotated to begin and end at arc ``phase``."""
    across = np.minimum(offset + spacing * np.arange(n_lanes), side)
    ends = np.where(np.arange(n_lanes) % 2 == 0, forward, -forward)
    start = np.where(ends > 0, 0.0, side)
    lanes = np.column_stack([start, across, side - start, across]).reshape(-1, 2)
    if axis == 1:
        lanes = lanes[:, ::-1]
    corners = np.concatenate([lanes, lanes[::-1][1:]])  # forward, then retraced
    arcs = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(corners, axis=0).T))])
    at = float(phase) % arcs[-1] if arcs[-1] > 0 else 0.0
    index = min(int(np.searchsorted(arcs, at, side="right")) - 1, len(arcs) - 2)
    gap = arcs[index + 1] - arcs[index]
    share = (at - arcs[index]) / gap if gap > 0 else 0.0
    here = corners[index] + share * (corners[index + 1] - corners[index])
    return np.concatenate([[here], corners[index + 1 :], corners[1 : index + 1], [here]])


def mower_routes(grid, team, side: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Routes of every lawnmower robot of ``team`` (:class:`~kinetrack.engine.state.Team`,
    in id order) on ``grid`` (:class:`~kinetrack.maps.OccupancyMap`): ``points`` (M, 2)
    [m], ``arc`` (M,) arc length from each route's start [m], and ``first`` (N + 1,)
    where robot ``i``'s route begins (``first[i]:first[i + 1]``; empty for a robot that
    does not mow)."""
    mower = int(RobotMotionCode.LAWNMOWER)
    labels, _ = grid.components()
    cost = np.full(grid.occupied.size, np.inf)
    parent = np.zeros(grid.occupied.size, dtype=np.int64)
    occupied = np.ascontiguousarray(grid.occupied)
    pieces, arcs = [], []
    first = np.zeros(team.pos.shape[0] + 1, dtype=np.int64)
    mowers = int(np.count_nonzero(team.motion == mower))
    for i in range(team.pos.shape[0]):
        if len(pieces) in (8, 1024) or (len(pieces) and len(pieces) % 65536 == 0):
            projected = 24 * (first[i] / len(pieces)) * mowers  # a point and its arc
            require_memory(
                f"routing {mowers} lawnmower robots on this map", int(projected),
                "use fewer mowers or a coarser map",
            )  # fmt: skip
        if team.motion[i] == mower:
            corners = lawnmower_corners(
                team.lane_axis[i], team.lane_offset[i], team.lane_forward[i],
                team.lane_count[i], side, 2.0 * team.sense_radius[i], team.lane_phase[i],
            )  # fmt: skip
            route = mower_route(occupied, labels, grid.resolution, corners, cost, parent)
            pieces.append(route)
            steps = np.hypot(*np.diff(route, axis=0).T) if len(route) > 1 else np.zeros(0)
            arcs.append(np.concatenate([[0.0], np.cumsum(steps)]))
        first[i + 1] = first[i] + (len(pieces[-1]) if team.motion[i] == mower else 0)
    if not pieces:
        return np.zeros((0, 2)), np.zeros(0), first
    return np.concatenate(pieces), np.concatenate(arcs), first


@njit(cache=True, error_model="numpy", inline="always")
def route_point(points, arc, begin, end, travelled):
    """The point at arc length ``travelled`` [m] (modulo its length) along the closed
    route ``points[begin:end]``."""
    length = arc[end - 1]
    if length <= 0.0:
        return points[begin, 0], points[begin, 1]
    s = travelled % length
    low, high = begin, end - 1
    while high - low > 1:  # the segment [low, high] holding s
        middle = (low + high) // 2
        if arc[middle] <= s:
            low = middle
        else:
            high = middle
    gap = arc[high] - arc[low]
    share = (s - arc[low]) / gap if gap > 0.0 else 0.0
    return (
        points[low, 0] + share * (points[high, 0] - points[low, 0]),
        points[low, 1] + share * (points[high, 1] - points[low, 1]),
    )


@njit(cache=True, error_model="numpy")
def route_positions(pos, t, speed, robot_id, points, arc, first):
    """Set ``pos`` (N, 2) to every robot's point on its route at time ``t`` [s]."""
    for i in range(pos.shape[0]):
        r = robot_id[i]
        pos[i, 0], pos[i, 1] = route_point(points, arc, first[r], first[r + 1], speed[i] * t)


def meeting_guide(occupied: np.ndarray, goal: int) -> np.ndarray:
    """For every cell, the next cell of a shortest route to cell ``goal`` (itself there),
    or -1 where the goal cannot be reached (occupied cells, other regions): (cells,)
    int64, from scipy's Dijkstra over the 8-neighbour grid graph."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    rows, cols = occupied.shape
    free = ~occupied
    index = np.arange(rows * cols).reshape(rows, cols)
    heads, tails, weights = [], [], []
    for d_row, d_col in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a_rows, b_rows = slice(0, rows - d_row), slice(d_row, rows)
        a_cols = slice(max(0, -d_col), cols - max(0, d_col))
        b_cols = slice(max(0, d_col), cols - max(0, -d_col))
        ok = free[a_rows, a_cols] & free[b_rows, b_cols]
        if d_row and d_col:  # both cells beside a diagonal move must be free
            ok = ok & free[a_rows, b_cols] & free[b_rows, a_cols]
        heads.append(index[a_rows, a_cols][ok])
        tails.append(index[b_rows, b_cols][ok])
        weights.append(np.full(int(ok.sum()), _SQRT2 if d_row and d_col else 1.0))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))),
        shape=(rows * cols, rows * cols),
    ).tocsr()
    _, predecessors = dijkstra(graph, directed=False, indices=goal, return_predecessors=True)
    guide = np.where(predecessors < 0, -1, predecessors).astype(np.int64)
    if free.ravel()[goal]:
        guide[goal] = goal
    return guide


@njit(cache=True, error_model="numpy")
def follow_guide(guide, resolution, cols, x, y, travel, meet_x, meet_y):
    """Move ``travel`` [m] from ``(x, y)`` along the guide's cell centres towards the
    meeting point (reached in its own cell), never past it. Returns ``(x, y, heading)``;
    the heading is that of the last move (NaN when there was none)."""
    rows = guide.shape[0] // cols
    heading = math.nan
    for _ in range(int(travel / resolution) + 4):
        if travel <= 0.0:
            break
        cell = _cell(y, resolution, rows) * cols + _cell(x, resolution, cols)
        nxt = guide[cell]
        if nxt < 0:
            break
        if nxt == cell:
            goal_x, goal_y = meet_x, meet_y
        else:
            goal_x, goal_y = _centre(nxt, cols, resolution)
        dx, dy = goal_x - x, goal_y - y
        distance = math.sqrt(dx * dx + dy * dy)
        if distance == 0.0:
            break
        heading = math.atan2(dy, dx)
        move = min(travel, distance)
        x += move * dx / distance
        y += move * dy / distance
        if move == distance:
            x, y = goal_x, goal_y
        travel -= move
    return x, y, heading
