"""The compiled step loop: move, sense, exchange, measure (docs/model.md sections 1 to 6).

Neighbour search uses a uniform grid (cell list) of ``cells_per_side^2`` cells of side
``>= r_c``, rebuilt each step by a counting sort, so a step costs O(N) for bounded density.
Each pair within ``r_c`` is visited once through a half stencil of neighbouring cells,
scanning positions copied into cell order so that the inner loop reads contiguous memory.

The kernels are free of I/O and configuration. Trouble is reported through the returned
status code (``STATUS_*``), which the Python wrapper turns into an exception.
"""

from __future__ import annotations

from numba import njit

from kinetrack.metrics import ACC_ONSETS, ACC_PAIRS, measure_step
from kinetrack.models.exchange import (
    FLOOD,
    NONE,
    ORACLE,
    PAIRWISE,
    adopt,
    choose_in_groups,
    offer,
    reset_sources,
    sense,
)
from kinetrack.models.motion import (
    ROBOT_CRW,
    ROBOT_REPLAY,
    crw_step,
    lawnmower_positions,
    replay_positions,
)

STATUS_OK = 0
STATUS_ESCAPED = 1  # a robot ended a step outside the arena (reflection failed)


@njit(cache=True, error_model="numpy")
def build_cells(
    pos, side, cell_size, cells_per_side, cell_start, cell_robots, sorted_pos, sorted_cell
):
    """Counting sort of robots into grid cells.

    After the call the robots of cell ``c`` are ``cell_robots[cell_start[c]:cell_start[c+1]]``
    in increasing index order; ``sorted_pos`` (N, 2) and ``sorted_cell`` (N,) hold their
    positions and cells in that sorted order. Returns ``STATUS_ESCAPED`` if a robot is
    outside the arena ``[0, side]^2`` (``side`` as given: ``cell_size * cells_per_side``
    can round below it).
    """
    m = cells_per_side
    n_cells = m * m
    for c in range(n_cells + 1):
        cell_start[c] = 0
    for i in range(pos.shape[0]):
        x = pos[i, 0]
        y = pos[i, 1]
        if not (0.0 <= x <= side and 0.0 <= y <= side):
            return STATUS_ESCAPED
        cx = min(int(x / cell_size), m - 1)
        cy = min(int(y / cell_size), m - 1)
        cell_start[cy * m + cx] += 1
    total = 0
    for c in range(n_cells):
        total += cell_start[c]
        cell_start[c] = total
    cell_start[n_cells] = total
    for i in range(pos.shape[0] - 1, -1, -1):
        x = pos[i, 0]
        y = pos[i, 1]
        c = min(int(y / cell_size), m - 1) * m + min(int(x / cell_size), m - 1)
        cell_start[c] -= 1
        slot = cell_start[c]
        cell_robots[slot] = i
        sorted_pos[slot, 0] = x
        sorted_pos[slot, 1] = y
        sorted_cell[slot] = c
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def visit_pairs(
    prev_pos,
    comm_radius,
    cells_per_side,
    cell_start,
    cell_robots,
    sorted_pos,
    sorted_cell,
    protocol,
    stamp,
    source,
    best,
    parent,
    count_onsets,
):
    """Visit every pair within ``comm_radius`` once; act for the protocol; count.

    Robot ``a`` (in sorted order, cell ``(cx, cy)``) is paired with the later robots of its
    own cell and of ``(cx+1, cy)``, one contiguous range, and with those of the three cells
    ``(cx-1..cx+1, cy+1)``, another. ``pairwise`` offers each robot its neighbour's
    estimate; ``flood`` joins their components in ``parent``. Returns ``(pairs, onsets)``:
    pairs within ``r_c`` now, and those of them farther than ``r_c`` apart at the previous
    step (when ``count_onsets``).
    """
    m = cells_per_side
    rc2 = comm_radius * comm_radius
    pairs = 0
    onsets = 0
    n = sorted_cell.shape[0]
    for a in range(n):
        c = sorted_cell[a]
        cy = c // m
        cx = c - cy * m
        xa = sorted_pos[a, 0]
        ya = sorted_pos[a, 1]
        row_end = cell_start[c + 2] if cx + 1 < m else cell_start[c + 1]
        up_begin = 0
        up_end = 0
        if cy + 1 < m:
            up = c + m
            up_begin = cell_start[up - 1] if cx > 0 else cell_start[up]
            up_end = cell_start[up + 2] if cx + 1 < m else cell_start[up + 1]
        for part in range(2):
            if part == 0:
                b_first, b_last = a + 1, row_end
            else:
                b_first, b_last = up_begin, up_end
            for b in range(b_first, b_last):
                dx = xa - sorted_pos[b, 0]
                dy = ya - sorted_pos[b, 1]
                if dx * dx + dy * dy <= rc2:
                    pairs += 1
                    i = cell_robots[a]
                    j = cell_robots[b]
                    if count_onsets:
                        px = prev_pos[i, 0] - prev_pos[j, 0]
                        py = prev_pos[i, 1] - prev_pos[j, 1]
                        if px * px + py * py > rc2:
                            onsets += 1
                    if protocol == PAIRWISE:
                        best[i], source[i] = offer(i, best[i], source[i], j, stamp[j])
                        best[j], source[j] = offer(j, best[j], source[j], i, stamp[i])
                    elif protocol == FLOOD:
                        # union of i's and j's components, inline (see offer's docstring)
                        ri = i
                        while parent[ri] != ri:
                            parent[ri] = parent[parent[ri]]
                            ri = parent[ri]
                        rj = j
                        while parent[rj] != rj:
                            parent[rj] = parent[parent[rj]]
                            rj = parent[rj]
                        if ri < rj:
                            parent[rj] = ri
                        elif rj < ri:
                            parent[ri] = rj
    return pairs, onsets


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps(
    first_step,
    last_step,
    block_start,
    pos,
    prev_pos,
    heading,
    lm_axis,
    lm_offset,
    lm_forward,
    lm_lanes,
    lm_phase,
    robot_motion,
    robot_speed,
    turn_noise,
    turn_draws,
    replay_pos,
    obs_draws,
    obs_noise,
    target_pos,
    target_vel,
    sense_radius,
    comm_radius,
    protocol,
    estimate,
    stamp,
    estimator,
    side,
    d_max,
    uninformed_error,
    dt,
    fresh_steps,
    window_first,
    cell_size,
    cells_per_side,
    cell_start,
    cell_robots,
    sorted_pos,
    sorted_cell,
    source,
    best,
    parent,
    gathered,
    gathered_stamp,
    changed,
    group_stamp,
    group_robot,
    acc,
    series,
):
    """Advance the run through steps ``first_step .. last_step`` (inclusive).

    Parameters
    ----------
    block_start : int, step whose draws are row 0 of ``turn_draws`` (B, N) and
        ``obs_draws`` (B, N, 2) (``obs_draws`` may have a single row when unused)
    pos, prev_pos : (N, 2) robot positions [m] now and one step earlier
    heading : (N,) CRW headings [rad]; lm_* : (N,) lawnmower lanes (see motion.py)
    robot_motion : 0 crw, 1 lawnmower, 2 replay (positions copied from ``replay_pos``)
    replay_pos : (steps + 1, N, 2) logged robot positions [m] (replay only; else unused)
    target_pos, target_vel : (steps + 1, 2) target path [m] and velocity [m/s]
    estimate : (N, 4) held estimates; stamp : (N,) int64 sensing step, -1 none
    window_first : first step of the steady-state window
    acc : (ACC_SIZE,) window sums; series : (steps, 3) or (0, 3)

    Returns
    -------
    status : int, ``STATUS_OK`` or ``STATUS_ESCAPED``
    """
    n = pos.shape[0]
    spacing = 2.0 * sense_radius
    need_series = series.shape[0] > 0
    for k in range(first_step, last_step + 1):
        row = k - block_start
        in_window = k >= window_first
        for i in range(n):
            prev_pos[i, 0] = pos[i, 0]
            prev_pos[i, 1] = pos[i, 1]
        # 1. move
        if robot_motion == ROBOT_CRW:
            crw_step(pos, heading, turn_draws[row], robot_speed, turn_noise, dt, side)
        elif robot_motion == ROBOT_REPLAY:
            replay_positions(pos, replay_pos, k)
        else:
            lawnmower_positions(
                pos,
                k * dt,
                lm_axis,
                lm_offset,
                lm_forward,
                lm_lanes,
                lm_phase,
                robot_speed,
                side,
                spacing,
            )
        tx = target_pos[k, 0]
        ty = target_pos[k, 1]
        # 2. sense
        obs_row = obs_draws[row if obs_noise > 0.0 else 0]
        sense(
            pos,
            tx,
            ty,
            target_vel[k, 0],
            target_vel[k, 1],
            sense_radius,
            k,
            estimate,
            stamp,
            obs_row,
            obs_noise,
            side,
        )
        # 3. exchange (and neighbour counts, which need the same pair search)
        need_pairs = in_window or protocol == PAIRWISE or protocol == FLOOD
        if need_pairs:
            status = build_cells(
                pos,
                side,
                cell_size,
                cells_per_side,
                cell_start,
                cell_robots,
                sorted_pos,
                sorted_cell,
            )
            if status != STATUS_OK:
                return status
            if protocol == PAIRWISE:
                reset_sources(stamp, source, best)
            elif protocol == FLOOD:
                for i in range(n):
                    parent[i] = i
            pairs, onsets = visit_pairs(
                prev_pos,
                comm_radius,
                cells_per_side,
                cell_start,
                cell_robots,
                sorted_pos,
                sorted_cell,
                protocol,
                stamp,
                source,
                best,
                parent,
                in_window,
            )
            if in_window:
                acc[ACC_PAIRS] += pairs
                acc[ACC_ONSETS] += onsets
        if protocol == FLOOD:
            for i in range(n):
                root = i
                while parent[root] != root:
                    root = parent[root]
                group_robot[i] = root
            for i in range(n):
                parent[i] = group_robot[i]
            choose_in_groups(parent, stamp, source, group_stamp, group_robot)
        elif protocol == ORACLE:
            for i in range(n):
                parent[i] = 0
            choose_in_groups(parent, stamp, source, group_stamp, group_robot)
        if protocol != NONE:
            adopt(source, estimate, stamp, gathered, gathered_stamp, changed)
        # 4. measure
        if in_window or need_series:
            measure_step(
                k,
                estimate,
                stamp,
                tx,
                ty,
                estimator,
                side,
                d_max,
                uninformed_error,
                dt,
                fresh_steps,
                acc,
                series,
                in_window,
            )
    return STATUS_OK
