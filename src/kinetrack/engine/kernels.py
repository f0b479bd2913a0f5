"""The compiled step loop: move, sense, exchange, measure (docs/model.md sections 1 to 6).

Neighbour search uses a uniform grid (cell list) of ``cells_per_side^2`` cells of side
``>= max r_c``, rebuilt each step by a counting sort, so a step costs O(N) for bounded
density. Each pair within range (``min(r_c,i, r_c,j)``) is visited once through a half
stencil of neighbouring cells, scanning positions copied into cell order so that the inner
loop reads contiguous memory.

The kernels take the containers of :mod:`kinetrack.engine.state` and are free of I/O and
configuration. Trouble is reported through the returned status code (``STATUS_*``), which
the Python wrapper acts on.
"""

from __future__ import annotations

import math

from numba import njit

from kinetrack.metrics import ACC_ONSETS, ACC_PAIRS, measure_breakdown, measure_step
from kinetrack.models.exchange import (
    FLOOD,
    NONE,
    ORACLE,
    PAIRWISE,
    adopt,
    choose_in_groups,
    limit_bandwidth,
    link_draw,
    reset_sources,
    sense,
)
from kinetrack.models.motion import (
    MIXED_MOTION,
    ROBOT_CRW,
    ROBOT_LAWNMOWER,
    ROBOT_REPLAY,
    crw_move,
    crw_step,
    lawnmower_point,
    lawnmower_positions,
    rendezvous_move,
    replay_positions,
)

STATUS_OK = 0
STATUS_ESCAPED = 1  # a robot ended a step outside the arena (reflection failed)
STATUS_LOG_FULL = 2  # the contact log is full: rerun with a larger one


@njit(cache=True, error_model="numpy")
def build_cells(
    pos, side, cell_size, cells_per_side, comm_radius, cell_start, cell_robots, sorted_pos,
    sorted_cell, sorted_comm,
):  # fmt: skip
    """Counting sort of robots into grid cells.

    After the call the slots of cell ``c`` are ``work.cell_robots[cell_start[c]:
    cell_start[c+1]]`` in increasing order; ``sorted_pos`` (N, 2), ``sorted_cell`` (N,)
    and (mixed radii) ``sorted_comm`` hold their positions, cells and r_c in that order.
    ``sorted_comm`` is filled when it has rows (mixed radii). Returns ``STATUS_ESCAPED``
    if a robot is outside the arena ``[0, side]^2``.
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
    if sorted_comm.shape[0] > 0:
        for slot in range(pos.shape[0]):
            sorted_comm[slot] = comm_radius[cell_robots[slot]]
    return STATUS_OK


@njit(cache=True, error_model="numpy", inline="always")
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True, error_model="numpy", inline="always")
def offer(receiver, best, source, giver, giver_stamp):
    """Pairwise rule with slots as robot ids (storage in id order): ``receiver`` (holding
    ``best``, chosen from ``source``) considers ``giver``'s estimate stamped
    ``giver_stamp``; returns the new ``(best, source)``.

    Scalars only: numba keeps array reference counting around calls that take arrays,
    which costs several times the comparison itself in the pair loop.
    """
    if giver_stamp > best:
        return giver_stamp, giver
    if giver_stamp == best and source != receiver and giver < source:
        return best, giver
    return best, source


@njit(cache=True, error_model="numpy", inline="always")
def offer_both(stamp, best, source, robot_id, i, j):
    """Pairwise rule for one target (``stamp``, ``best``, ``source`` (N,) rows of it) in
    any storage order: robots ``i`` and ``j`` each consider the other's estimate (freshest
    wins; ties keep a robot's own, else the lower robot id)."""
    sj = stamp[j]
    if sj > best[i]:
        best[i] = sj
        source[i] = j
    elif sj == best[i] and source[i] != i and robot_id[j] < robot_id[source[i]]:
        source[i] = j
    si = stamp[i]
    if si > best[j]:
        best[j] = si
        source[j] = i
    elif si == best[j] and source[j] != j and robot_id[i] < robot_id[source[j]]:
        source[j] = i


@njit(cache=True, error_model="numpy", inline="always")
def stencil(a, c, m, cell_start):
    """Slot ranges paired with slot ``a`` of cell ``c`` (of ``m`` per side): the rest of
    its row, ``a + 1 .. row_end`` (its own cell and ``(cx+1, cy)``), and the three cells
    above, ``up_begin .. up_end``."""
    cy = c // m
    cx = c - cy * m
    row_end = cell_start[c + 2] if cx + 1 < m else cell_start[c + 1]
    up_begin = 0
    up_end = 0
    if cy + 1 < m:
        up = c + m
        up_begin = cell_start[up - 1] if cx > 0 else cell_start[up]
        up_end = cell_start[up + 2] if cx + 1 < m else cell_start[up + 1]
    return row_end, up_begin, up_end


@njit(cache=True, error_model="numpy")
def visit_pairs_lean(
    prev_pos, comm_radius, cells_per_side, cell_start, cell_robots, sorted_pos, sorted_cell,
    protocol, stamp, source, best, parent, count_onsets,
):  # fmt: skip
    """:func:`visit_pairs` for the paper's model: one target (``stamp``, ``source``,
    ``best`` are its (N,) rows), one radius, every link working, no contact log, robots
    stored in id order. The model's hot loop, kept free of the options' branches (and of
    containers, which cost numba reference counting per call). Returns ``(pairs, onsets)``.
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
                        ri = _find(parent, i)
                        rj = _find(parent, j)
                        if ri < rj:
                            parent[rj] = ri
                        elif rj < ri:
                            parent[ri] = rj
    return pairs, onsets


@njit(cache=True, error_model="numpy")
def visit_pairs(
    step, settings, prev_pos, robot_id, stamp, cell_start, cell_robots, sorted_pos,
    sorted_cell, sorted_comm, source, best, parent, contact_robots, contact_start,
    contact_end, contact_open, contact_sizes, count_onsets, initial,
):  # fmt: skip
    """Visit every pair within range once; log, act for the protocol, count.

    Slot ``a`` (in cell order, cell ``(cx, cy)``) is paired with the later slots of its
    own cell and of ``(cx+1, cy)``, one contiguous range, and with those of the three cells
    ``(cx-1..cx+1, cy+1)``, another. A pair whose link succeeds (``link_success``)
    exchanges: ``pairwise`` offers each robot its neighbour's estimates, ``flood`` joins
    their components in ``work.parent``. A pair that was out of range at the previous step
    is an onset; with a contact log it opens a contact (``initial``: every pair opens one
    at step 0). Returns ``(pairs, onsets, status)``. The paper's model (one target, one
    radius, no link loss, no log) takes :func:`visit_pairs_lean` instead.
    """
    m = settings.cells_per_side
    protocol = settings.protocol
    uniform = settings.uniform_comm
    rc = settings.comm_radius  # the largest radius when they differ
    rc2 = rc * rc
    lossy = settings.link_success < 1.0
    logging = contact_start.shape[0] > 0
    n_targets = stamp.shape[0]
    pairs = 0
    onsets = 0
    n = sorted_cell.shape[0]
    for a in range(n):
        xa = sorted_pos[a, 0]
        ya = sorted_pos[a, 1]
        row_end, up_begin, up_end = stencil(a, sorted_cell[a], m, cell_start)
        for part in range(2):
            b_first, b_last = (a + 1, row_end) if part == 0 else (up_begin, up_end)
            for b in range(b_first, b_last):
                dx = xa - sorted_pos[b, 0]
                dy = ya - sorted_pos[b, 1]
                distance2 = dx * dx + dy * dy
                if distance2 > rc2:  # rc2 is the largest r_c squared: exact for one radius
                    continue
                pair_rc2 = rc2
                if not uniform:
                    r = min(sorted_comm[a], sorted_comm[b])
                    pair_rc2 = r * r
                    if distance2 > pair_rc2:
                        continue
                pairs += 1
                i = cell_robots[a]
                j = cell_robots[b]
                if count_onsets:
                    px = prev_pos[i, 0] - prev_pos[j, 0]
                    py = prev_pos[i, 1] - prev_pos[j, 1]
                    if px * px + py * py > pair_rc2:
                        onsets += 1
                if logging:
                    px = prev_pos[i, 0] - prev_pos[j, 0]
                    py = prev_pos[i, 1] - prev_pos[j, 1]
                    if initial or px * px + py * py > pair_rc2:
                        status = open_contact(
                            contact_robots, contact_start, contact_end, contact_open,
                            contact_sizes, robot_id[i], robot_id[j], step,
                        )  # fmt: skip
                        if status != STATUS_OK:
                            return pairs, onsets, status
                if lossy:
                    draw = link_draw(settings.link_key, step, robot_id[i], robot_id[j])
                    if not draw < settings.link_success:
                        continue
                if protocol == PAIRWISE:
                    for t in range(n_targets):
                        offer_both(stamp[t], best[t], source[t], robot_id, i, j)
                elif protocol == FLOOD:
                    ri = _find(parent, i)
                    rj = _find(parent, j)
                    if ri < rj:
                        parent[rj] = ri
                    elif rj < ri:
                        parent[ri] = rj
    return pairs, onsets, STATUS_OK


@njit(cache=True, error_model="numpy", inline="always")
def open_contact(robots, start, end, open_list, sizes, id_i, id_j, step):
    """Append a contact of robots ``id_i``, ``id_j`` starting at ``step`` to the log
    (:class:`~kinetrack.engine.state.ContactLog` arrays)."""
    count = sizes[0]
    if count >= start.shape[0]:
        return STATUS_LOG_FULL
    robots[count, 0] = min(id_i, id_j)
    robots[count, 1] = max(id_i, id_j)
    start[count] = step
    end[count] = -1
    open_list[sizes[1]] = count
    sizes[0] = count + 1
    sizes[1] += 1
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def close_contacts(step, settings, pos, comm_radius, slot_of, robots, end, open_list, sizes):
    """End the open contacts whose pair is out of range at ``step`` (end = ``step``)."""
    kept = 0
    for u in range(sizes[1]):
        c = open_list[u]
        i = slot_of[robots[c, 0]]
        j = slot_of[robots[c, 1]]
        r = settings.comm_radius
        if not settings.uniform_comm:
            r = min(comm_radius[i], comm_radius[j])
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        if dx * dx + dy * dy > r * r:
            end[c] = step
        else:
            open_list[kept] = c
            kept += 1
    sizes[1] = kept


@njit(cache=True, error_model="numpy")
def move_mixed(step, row, settings, team, stamp, turns):
    """Step 1 for a team whose robots do not all share crw, lawnmower or replay: each
    robot moves by its own model (docs/model.md section 2, and "Rendezvous")."""
    kick = settings.turn_noise * math.sqrt(settings.dt)
    side = settings.side
    motion = settings.team_motion
    for i in range(team.pos.shape[0]):
        m = team.motion[i] if motion == MIXED_MOTION else motion
        x, y, h = team.pos[i, 0], team.pos[i, 1], team.heading[i]
        if m == ROBOT_LAWNMOWER:
            x, y = lawnmower_point(
                team.lane_phase[i] + team.speed[i] * (step * settings.dt), team.lane_axis[i],
                team.lane_offset[i], team.lane_forward[i], team.lane_count[i], side,
                2.0 * team.sense_radius[i],
            )  # fmt: skip
        elif m == ROBOT_CRW:
            x, y, h = crw_move(x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side)
        else:  # rendezvous: fresh means some estimate no older than tau_fresh now
            fresh = False
            for t in range(stamp.shape[0]):
                if stamp[t, i] >= 0 and (step - 1) - stamp[t, i] <= settings.fresh_steps:
                    fresh = True
            x, y, h = rendezvous_move(
                x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side, fresh,
                0.5 * team.comm_radius[i], settings.meet_x, settings.meet_y,
            )  # fmt: skip
        team.pos[i, 0] = x
        team.pos[i, 1] = y
        team.heading[i] = h


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps(
    first_step, last_step, block_start, settings, team, targets, estimates, draws, work, acc,
    contacts,
):  # fmt: skip
    """Advance the run through steps ``first_step .. last_step`` (inclusive).

    ``block_start`` is the step whose draws are row 0 of ``draws.turns`` and
    ``draws.observation``. Containers as in :mod:`kinetrack.engine.state`; ``acc`` is
    :class:`kinetrack.metrics.Accumulators`. Returns ``STATUS_OK``, ``STATUS_ESCAPED``
    or ``STATUS_LOG_FULL`` (the run must then be restarted).

    The steps are handed the arrays they touch, unpacked here once per block: a
    function that takes a container and calls another costs numba about 200 ns a call
    (reference counts of every array in it), which would double the cost of a small team.
    """
    pos = team.pos
    prev_pos = team.prev_pos
    heading = team.heading
    speed = team.speed
    sense_radius = team.sense_radius
    comm_radius = team.comm_radius
    robot_id = team.robot_id
    slot_of = team.slot_of
    group = team.group
    value = estimates.value
    stamp = estimates.stamp
    hops = estimates.hops
    targets_pos = targets.pos
    targets_vel = targets.vel
    turns = draws.turns
    observation = draws.observation
    total = acc.total
    by_target = acc.by_target
    by_group = acc.by_group
    hop_counts = acc.hop_counts
    series = acc.series
    cell_start = work.cell_start
    cell_robots = work.cell_robots
    sorted_pos = work.sorted_pos
    sorted_cell = work.sorted_cell
    sorted_comm = work.sorted_comm
    source = work.source
    best = work.best
    parent = work.parent
    group_stamp = work.group_stamp
    group_robot = work.group_robot
    gathered = work.gathered
    gathered_stamp = work.gathered_stamp
    changed = work.changed
    gains = work.gains
    contact_robots = contacts.robots
    contact_start = contacts.start
    contact_end = contacts.end
    contact_open = contacts.open
    contact_sizes = contacts.sizes
    n = pos.shape[0]
    motion = settings.team_motion
    need_series = series.shape[0] > 0
    protocol = settings.protocol
    logging = contact_start.shape[0] > 0
    general = (
        not settings.uniform_comm or settings.link_success < 1.0 or logging or stamp.shape[0] > 1
    )
    breakdown = by_group.shape[0] + hop_counts.shape[0] > 0
    stamp_0, source_0, best_0 = stamp[0], source[0], best[0]  # target 0's rows, for the lean loop
    limited = settings.bandwidth > 0 and settings.bandwidth < stamp.shape[0]
    for k in range(first_step, last_step + 1):
        row = k - block_start
        in_window = k >= settings.window_first
        for i in range(n):
            prev_pos[i, 0] = pos[i, 0]
            prev_pos[i, 1] = pos[i, 1]
        # 1. move
        if motion == ROBOT_CRW:
            crw_step(
                pos, heading, turns[row], speed, settings.turn_noise, settings.dt, settings.side
            )
        elif motion == ROBOT_REPLAY:
            replay_positions(pos, draws.replay, k, robot_id)
        elif motion == ROBOT_LAWNMOWER:
            lawnmower_positions(
                pos, k * settings.dt, team.lane_axis, team.lane_offset, team.lane_forward,
                team.lane_count, team.lane_phase, speed, settings.side, sense_radius,
            )  # fmt: skip
        else:
            move_mixed(k, row, settings, team, stamp, turns)
        # 2. sense
        obs_row = observation[row if settings.obs_noise > 0.0 else 0]
        sense(
            pos, sense_radius, targets_pos, targets_vel, k, value, stamp, hops, obs_row,
            settings.obs_noise, settings.side,
        )  # fmt: skip
        # 3. exchange (and neighbour counts, onsets and contacts: the same pair search)
        if logging:
            close_contacts(
                k, settings, pos, comm_radius, slot_of, contact_robots, contact_end,
                contact_open, contact_sizes,
            )  # fmt: skip
        if in_window or protocol == PAIRWISE or protocol == FLOOD or logging:
            status = build_cells(
                pos, settings.side, settings.cell_size, settings.cells_per_side, comm_radius,
                cell_start, cell_robots, sorted_pos, sorted_cell, sorted_comm,
            )  # fmt: skip
            if status != STATUS_OK:
                return status
            if protocol == PAIRWISE:
                reset_sources(stamp, source, best)
            elif protocol == FLOOD:
                for i in range(n):
                    parent[i] = i
            if general:
                pairs, onsets, status = visit_pairs(
                    k, settings, prev_pos, robot_id, stamp, cell_start, cell_robots,
                    sorted_pos, sorted_cell, sorted_comm, source, best, parent, contact_robots,
                    contact_start, contact_end, contact_open, contact_sizes, in_window, False,
                )  # fmt: skip
            else:
                pairs, onsets = visit_pairs_lean(
                    prev_pos, settings.comm_radius, settings.cells_per_side, cell_start,
                    cell_robots, sorted_pos, sorted_cell, protocol, stamp_0, source_0, best_0,
                    parent, in_window,
                )  # fmt: skip
            if status != STATUS_OK:
                return status
            if in_window:
                total[ACC_PAIRS] += pairs
                total[ACC_ONSETS] += onsets
        if protocol == FLOOD:
            for i in range(n):
                group_robot[i] = _find(parent, i)
            for i in range(n):
                parent[i] = group_robot[i]
        elif protocol == ORACLE:
            for i in range(n):
                parent[i] = 0
        if protocol == FLOOD or protocol == ORACLE:
            choose_in_groups(parent, stamp, robot_id, source, group_stamp, group_robot)
        if protocol != NONE:
            if limited:
                limit_bandwidth(source, stamp, settings.bandwidth, gains)
            adopt(source, value, stamp, hops, gathered, gathered_stamp, changed)
        # 4. measure
        if in_window or need_series:
            measure_step(
                k, value, stamp, hops, targets_pos, settings.estimator, settings.side,
                settings.d_max, settings.uninformed_error, settings.dt, settings.fresh_steps,
                total, by_target, series, in_window,
            )  # fmt: skip
            if in_window and breakdown:
                measure_breakdown(
                    k, value, stamp, hops, targets_pos, group, settings.estimator,
                    settings.side, settings.d_max, settings.uninformed_error, settings.dt,
                    by_group, hop_counts,
                )  # fmt: skip
    return STATUS_OK
