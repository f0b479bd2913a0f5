"""The pair search (docs/model.md section 3): a cell list, and every pair within range
visited once, for neighbour counts, encounter onsets, contacts and the exchange.

Neighbour search uses a uniform grid (cell list) of ``cells_per_side^2`` cells of side
``>= max r_c``, rebuilt each step by a counting sort, so a step costs O(N) for bounded
density. Each pair within range (``min(r_c,i, r_c,j)``) is visited once through a half
stencil of neighbouring cells, scanning positions copied into cell order so that the inner
loop reads contiguous memory. The paper's model has its own lean loop
(:func:`visit_pairs_lean`); every option goes through :func:`visit_pairs`.
"""

from __future__ import annotations

from numba import njit

from kinetrack.models.exchange import FLOOD, PAIRWISE, link_draw
from kinetrack.models.sight import segment_clear, surely_clear

STATUS_OK = 0
STATUS_ESCAPED = 1  # a robot ended a step outside the arena (reflection failed)
STATUS_LOG_FULL = 2  # the contact log is full: rerun with a larger one


@njit(cache=True, error_model="numpy")
def build_cells(
    pos, side, cell_size, cells_per_side, comm_radius, cell_start, cell_robots, sorted_pos,
    sorted_cell, sorted_comm,
):  # fmt: skip
    """Counting sort of robots into grid cells.

    After the call the slots of cell ``c`` are ``cell_robots[cell_start[c]:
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
def _join(parent, i, j):
    """Join the flood's components of robots ``i`` and ``j`` (the lower root wins)."""
    ri = _find(parent, i)
    rj = _find(parent, j)
    if ri < rj:
        parent[rj] = ri
    elif rj < ri:
        parent[ri] = rj


@njit(cache=True, error_model="numpy", inline="always")
def _apart(prev_pos, i, j, rc2):
    """Whether robots ``i`` and ``j`` were further apart than ``sqrt(rc2)`` at the previous
    step (a pair in range now is then an encounter onset)."""
    px = prev_pos[i, 0] - prev_pos[j, 0]
    py = prev_pos[i, 1] - prev_pos[j, 1]
    return px * px + py * py > rc2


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
def offer_ranked(receiver, best, source, source_rank, giver, giver_rank, giver_stamp):
    """:func:`offer` in any storage order: ties go to the lower robot id (``*_rank``)
    rather than the lower slot. Scalars only, for the same reason."""
    if giver_stamp > best:
        return giver_stamp, giver
    if giver_stamp == best and source != receiver and giver_rank < source_rank:
        return best, giver
    return best, source


@njit(cache=True, error_model="numpy", inline="always")
def would_change(receiver, best, source, source_rank, giver_rank, giver_stamp):
    """Whether :func:`offer_ranked` of the giver's estimate would change the receiver's
    choice (the same conditions, without making the offer)."""
    return giver_stamp > best or (
        giver_stamp == best and source != receiver and giver_rank < source_rank
    )


@njit(cache=True, error_model="numpy")
def visit_pairs_lean(
    prev_pos, comm_radius, cells_per_side, cell_start, cell_robots, sorted_pos, sorted_cell,
    protocol, stamp, source, best, parent, count_onsets,
):  # fmt: skip
    """:func:`visit_pairs` for the paper's model: one target (``stamp``, ``source``,
    ``best`` are its (N,) rows), one radius, every link working, no contact log, robots
    stored in id order. The model's hot loop, kept free of the options' branches (and of
    containers, which cost numba reference counting per call). Returns ``(pairs, onsets)``.
    Robots kept in cell order take :func:`kinetrack.engine.storage.visit_pairs_sorted`.
    """
    return lean_pairs(
        False, False, prev_pos, comm_radius, cells_per_side, cell_start, cell_robots,
        sorted_pos, sorted_cell, cell_robots, protocol, stamp, source, best, parent,
        count_onsets,
    )  # fmt: skip


@njit(error_model="numpy", inline="always")
def lean_pairs(
    in_place, ranked, prev_pos, comm_radius, cells_per_side, cell_start, cell_robots,
    sorted_pos, sorted_cell, robot_id, protocol, stamp, source, best, parent, count_onsets,
):  # fmt: skip
    """The body of the lean pair loops; ``in_place`` and ``ranked`` are constants at each
    (inlined) call. ``in_place``: the robots' slots are themselves in the order of
    ``sorted_cell``, and ``sorted_pos`` is the team's positions (``cell_robots`` is not
    read). ``ranked``: slots are not robot ids, so a tie in stamp goes to the lower
    ``robot_id`` rather than the lower slot (:func:`offer_by_id`)."""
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
                    i = a if in_place else cell_robots[a]
                    j = b if in_place else cell_robots[b]
                    if count_onsets and _apart(prev_pos, i, j, rc2):
                        onsets += 1
                    if protocol == PAIRWISE and ranked:
                        offer_by_id(i, j, stamp, source, best, robot_id)
                        offer_by_id(j, i, stamp, source, best, robot_id)
                    elif protocol == PAIRWISE:
                        best[i], source[i] = offer(i, best[i], source[i], j, stamp[j])
                        best[j], source[j] = offer(j, best[j], source[j], i, stamp[i])
                    elif protocol == FLOOD:
                        _join(parent, i, j)
    return pairs, onsets


@njit(cache=True, error_model="numpy", inline="always")
def visit_every_pair(
    pos, prev_pos, side, comm_radius, protocol, stamp, source, best, parent, count_onsets
):  # fmt: skip
    """:func:`visit_pairs_lean` for a small team, without the cell list: every pair
    ``i < j`` is tested, which costs less than building the cells for a few robots
    (kernel plan: ``every_pair``). The same pairs (the same squared distance), and so the
    same counts and the same choices, whose outcome does not depend on the order of the
    pairs. ``pos``/``prev_pos`` (N, 2) [m] by robot id; ``stamp``, ``source``, ``best``
    target 0's (N,) rows. Returns ``(pairs, onsets, status)``, ``status``
    ``STATUS_ESCAPED`` if a robot is outside the arena ``[0, side]^2`` (as
    :func:`build_cells` would)."""
    n = pos.shape[0]
    rc2 = comm_radius * comm_radius
    pairs = 0
    onsets = 0
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        if not (0.0 <= x <= side and 0.0 <= y <= side):
            return pairs, onsets, STATUS_ESCAPED
        for j in range(i + 1, n):
            dx = x - pos[j, 0]
            dy = y - pos[j, 1]
            if dx * dx + dy * dy <= rc2:
                pairs += 1
                if count_onsets and _apart(prev_pos, i, j, rc2):
                    onsets += 1
                if protocol == PAIRWISE:
                    best[i], source[i] = offer(i, best[i], source[i], j, stamp[j])
                    best[j], source[j] = offer(j, best[j], source[j], i, stamp[i])
                elif protocol == FLOOD:
                    _join(parent, i, j)
    return pairs, onsets, STATUS_OK


@njit(cache=True, error_model="numpy", inline="always")
def choose_by_freshness(pos, side, comm_radius, stamp, source, order):
    """The pairwise choice of every robot without a pair search, for a step whose pairs
    are not counted (before the window): each robot takes the first robot within
    ``comm_radius`` in order of freshness that is fresher than itself, or keeps its own.

    ``pos`` (N, 2) [m] positions now; ``stamp`` (N,) one target's stamps after sensing
    (robots by id); ``source`` (N,) is set to each robot's choice of that target.
    ``order`` (N,) is a permutation of the robots kept from call to call: it is sorted
    here (insertion sort, cheap on the last step's nearly sorted order) by stamp, newest
    first, then by id, so the first fresher robot in range is :func:`offer`'s choice over all pairs
    (the newest stamp in range, the lowest id among equal ones; a tie with its own keeps
    its own), with the same squared distance, so the same pairs are in range.

    A robot's walk stops at the first robot in range or the first one no fresher than
    itself: short in a dense team, where :func:`visit_pairs_lean` visits many pairs
    that change nothing, and in a small one (kernel plan: ``by_freshness``). Returns
    ``STATUS_ESCAPED`` if a robot is outside the arena ``[0, side]^2`` (as
    :func:`build_cells` would), else ``STATUS_OK``.
    """
    n = pos.shape[0]
    for a in range(1, n):
        robot = order[a]
        robot_stamp = stamp[robot]
        b = a - 1
        while b >= 0:
            before = order[b]
            before_stamp = stamp[before]
            if before_stamp > robot_stamp or (before_stamp == robot_stamp and before < robot):
                break
            order[b + 1] = before
            b -= 1
        order[b + 1] = robot
    rc2 = comm_radius * comm_radius
    for i in range(n):
        source[i] = i
        own = stamp[i]
        x = pos[i, 0]
        y = pos[i, 1]
        if not (0.0 <= x <= side and 0.0 <= y <= side):
            return STATUS_ESCAPED
        for a in range(n):
            j = order[a]
            if stamp[j] <= own:
                break
            dx = x - pos[j, 0]
            dy = y - pos[j, 1]
            if dx * dx + dy * dy <= rc2:
                source[i] = j
                break
    return STATUS_OK


@njit(error_model="numpy", inline="always")
def offer_by_id(receiver, giver, stamp, source, best, robot_id):
    """The pairwise rule of :func:`offer_ranked` on (N,) rows, written without branches:
    in a large team the rows of a neighbour are seldom in cache, and a branch on them
    stalls the loop until memory answers (this form halved the pair loop of a million
    robots)."""
    giver_stamp = stamp[giver]
    held = best[receiver]
    held_source = source[receiver]
    newer = giver_stamp > held
    tie = (
        (giver_stamp == held)
        & (held_source != receiver)
        & (robot_id[giver] < robot_id[held_source])
    )
    best[receiver] = max(giver_stamp, held)
    source[receiver] = giver if newer | tie else held_source


@njit(cache=True, error_model="numpy")
def visit_pairs(step, settings, team, estimates, work, contacts, count_onsets, initial, sight):
    """Visit every pair within range once; log, act for the protocol, count.

    Containers as in :mod:`kinetrack.engine.state`. Slot ``a`` (in cell order, cell
    ``(cx, cy)``) is paired with the later slots of its own cell and of ``(cx+1, cy)``,
    one contiguous range, and with those of the three cells ``(cx-1..cx+1, cy+1)``,
    another. A pair of working robots (``settings.failures``: both ``fail_step`` later
    than ``step``) whose link succeeds (``link_success``), and that sees each other when
    ``sight`` (no occupied cell of the map on the segment between them), exchanges:
    ``pairwise`` offers each robot its neighbour's estimates, ``flood`` joins their
    components in ``work.parent``. A pair that was out of range at the previous step is
    an onset; with a contact log it opens a contact (``initial``: every pair opens one at
    step 0); both stay geometric, with or without sight. The line is traced only for a
    pair whose exchange would change something (:func:`would_change`; components not yet
    joined under ``flood``) and that the map's clearance does not already show clear:
    the same outcome, for a fraction of the traversals. Returns ``(pairs, onsets,
    status)``. The paper's model (one target, one radius, no link loss, no log, no
    failures) takes :func:`visit_pairs_lean` instead.
    """
    # One unpacking per step: the loop below reads plain arrays.
    cells_per_side = settings.cells_per_side
    protocol = settings.protocol
    uniform = settings.uniform_comm
    rc = settings.comm_radius
    link_success = settings.link_success
    link_key = settings.link_key
    map_resolution = settings.map_resolution
    failing = settings.failures
    prev_pos = team.prev_pos
    robot_id = team.robot_id
    fail_step = team.fail_step
    stamp = estimates.stamp
    cell_start = work.cell_start
    cell_robots = work.cell_robots
    sorted_pos = work.sorted_pos
    sorted_cell = work.sorted_cell
    sorted_comm = work.sorted_comm
    source = work.source
    best = work.best
    parent = work.parent
    occupied = work.occupied
    clearance = work.clearance
    contact_robots = contacts.robots
    contact_start = contacts.start
    contact_end = contacts.end
    contact_open = contacts.open
    contact_sizes = contacts.sizes
    m = cells_per_side
    rc2 = rc * rc
    lossy = link_success < 1.0
    logging = contact_start.shape[0] > 0
    n_targets = stamp.shape[0]
    pairs = 0
    onsets = 0
    n = sorted_cell.shape[0]
    for a in range(n):
        xa = sorted_pos[a, 0]
        ya = sorted_pos[a, 1]
        c = sorted_cell[a]  # the stencil of visit_pairs_lean, inlined: a helper returning a
        cy = c // m  # tuple costs the loop a third of its speed
        cx = c - cy * m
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
                distance2 = dx * dx + dy * dy
                if distance2 > rc2:  # rc2 is the largest r_c squared: exact for one radius
                    continue
                pair_rc2 = rc2
                if not uniform:
                    r = min(sorted_comm[a], sorted_comm[b])
                    pair_rc2 = r * r
                    if distance2 > pair_rc2:
                        continue
                i = cell_robots[a]
                j = cell_robots[b]
                if failing and (fail_step[i] <= step or fail_step[j] <= step):
                    continue  # a failed robot gives and takes nothing
                pairs += 1
                if count_onsets and _apart(prev_pos, i, j, pair_rc2):
                    onsets += 1
                if logging:
                    if initial or _apart(prev_pos, i, j, pair_rc2):
                        status = open_contact(
                            contact_robots, contact_start, contact_end, contact_open,
                            contact_sizes, robot_id[i], robot_id[j], step,
                        )  # fmt: skip
                        if status != STATUS_OK:
                            return pairs, onsets, status
                if lossy:
                    draw = link_draw(link_key, step, robot_id[i], robot_id[j])
                    if not draw < link_success:
                        continue
                if sight:
                    if protocol == PAIRWISE:
                        useful = False
                        for t in range(n_targets):
                            if would_change(
                                i, best[t, i], source[t, i], robot_id[source[t, i]],
                                robot_id[j], stamp[t, j],
                            ) or would_change(
                                j, best[t, j], source[t, j], robot_id[source[t, j]],
                                robot_id[i], stamp[t, i],
                            ):  # fmt: skip
                                useful = True
                                break
                    else:
                        useful = protocol == FLOOD and _find(parent, i) != _find(parent, j)
                    if not useful:
                        continue  # nothing to pass on, whether they see each other or not
                    xb = sorted_pos[b, 0]
                    yb = sorted_pos[b, 1]
                    if not (
                        surely_clear(clearance, map_resolution, xa, ya, xb, yb)
                        or surely_clear(clearance, map_resolution, xb, yb, xa, ya)
                        or segment_clear(occupied, map_resolution, xa, ya, xb, yb)
                    ):
                        continue  # a wall between them: in contact, but no exchange
                if protocol == PAIRWISE:
                    id_i = robot_id[i]
                    id_j = robot_id[j]
                    for t in range(n_targets):
                        held = source[t, i]
                        best[t, i], source[t, i] = offer_ranked(
                            i, best[t, i], held, robot_id[held], j, id_j, stamp[t, j]
                        )
                        held = source[t, j]
                        best[t, j], source[t, j] = offer_ranked(
                            j, best[t, j], held, robot_id[held], i, id_i, stamp[t, i]
                        )
                elif protocol == FLOOD:
                    _join(parent, i, j)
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
def close_contacts(step, settings, team, contacts):
    """End the open contacts whose pair is out of range at ``step`` (end = ``step``), or
    one of whose robots has failed; a pair's range is ``settings.comm_radius`` when
    ``settings.uniform_comm``, else the smaller of their radii."""
    pos = team.pos
    comm_radius = team.comm_radius
    slot_of = team.slot_of
    fail_step = team.fail_step
    robots = contacts.robots
    end = contacts.end
    open_list = contacts.open
    sizes = contacts.sizes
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
        failed = settings.failures and (fail_step[i] <= step or fail_step[j] <= step)
        if failed or dx * dx + dy * dy > r * r:
            end[c] = step
        else:
            open_list[kept] = c
            kept += 1
    sizes[1] = kept
