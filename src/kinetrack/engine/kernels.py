"""The compiled step loop: move, sense, exchange, measure (docs/model.md sections 1 to 6).

The pair search (cell list, pairs within range, contacts) is in :mod:`.pairs`, and that
of robots kept in cell order in :mod:`.storage`.

The kernels take the containers of :mod:`kinetrack.engine.state`, field by field
(:func:`kernel_arguments`), and are free of I/O and configuration. Trouble is reported
through the returned status code (``STATUS_*``), which the Python wrapper acts on.
"""

from __future__ import annotations

import itertools
import math

from numba import njit

from kinetrack.codes import MIXED_MOTION, ROBOT_REPLAY
from kinetrack.engine.pairs import (
    STATUS_OK,
    _find,
    build_cells,
    choose_by_freshness,
    close_contacts,
    visit_every_pair,
    visit_pairs,
    visit_pairs_lean,
)
from kinetrack.engine.state import (
    ContactLog,
    Draws,
    Estimates,
    Settings,
    Targets,
    Team,
    Workspace,
)
from kinetrack.engine.storage import (
    SEARCH_FRESH,
    SEARCH_IN_PLACE,
    track_drift,
    visit_pairs_fresh,
    visit_pairs_sorted,
    walk_in_cell_order,
)
from kinetrack.metrics import (
    ACC_MEAN_NEIGHBORS,
    ACC_MEAN_ONSETS,
    ACC_ONSETS,
    ACC_PAIRS,
    Accumulators,
    measure_breakdown,
    measure_priors,
    measure_step,
)
from kinetrack.models.exchange import (
    FLOOD,
    NONE,
    ORACLE,
    PAIRWISE,
    adopt,
    choose_in_groups,
    limit_bandwidth,
    reset_sources,
    sense,
)
from kinetrack.models.failures import oracle_groups, stop_failed
from kinetrack.models.motion import (
    ROBOT_CRW,
    ROBOT_LAWNMOWER,
    crw_move,
    crw_move_map,
    crw_step,
    crw_step_map,
    lawnmower_point,
    lawnmower_positions,
    rendezvous_move,
    rendezvous_move_map,
    replay_positions,
)
from kinetrack.models.routes import route_point, route_positions


@njit(cache=True, error_model="numpy")
def move_mixed(step, row, settings, team, estimates, draws, work):
    """Step 1 for a team whose robots do not all share crw, lawnmower or replay: each
    robot moves by its own model (docs/model.md section 2, "Rendezvous" and section 16).
    Containers as in :mod:`kinetrack.engine.state`; ``row`` is the step's row of
    ``draws.turns``; on a map the workspace's map arrays (each (0, ...) without one)
    give the walls, the mowers' routes and the way to the meeting point."""
    stamp = estimates.stamp
    turns = draws.turns
    occupied = work.occupied
    clearance = work.clearance
    guide = work.guide
    route_points = work.route_points
    route_arc = work.route_arc
    route_first = work.route_first
    kick = settings.turn_noise * math.sqrt(settings.dt)
    side = settings.side
    motion = settings.team_motion
    on_map = occupied.shape[0] > 0
    resolution = settings.map_resolution
    for i in range(team.pos.shape[0]):
        m = team.motion[i] if motion == MIXED_MOTION else motion
        x, y, h = team.pos[i, 0], team.pos[i, 1], team.heading[i]
        if m == ROBOT_LAWNMOWER and on_map:
            r = team.robot_id[i]
            x, y = route_point(
                route_points, route_arc, route_first[r], route_first[r + 1],
                team.speed[i] * (step * settings.dt),
            )  # fmt: skip
        elif m == ROBOT_LAWNMOWER:
            x, y = lawnmower_point(
                team.lane_phase[i] + team.speed[i] * (step * settings.dt), team.lane_axis[i],
                team.lane_offset[i], team.lane_forward[i], team.lane_count[i], side,
                2.0 * team.sense_radius[i],
            )  # fmt: skip
        elif m == ROBOT_CRW and on_map:
            x, y, h = crw_move_map(
                x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side, occupied,
                clearance, resolution,
            )  # fmt: skip
        elif m == ROBOT_CRW:
            x, y, h = crw_move(x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side)
        else:  # rendezvous: fresh means some estimate no older than tau_fresh now
            fresh = False
            for t in range(stamp.shape[0]):
                if stamp[t, i] >= 0 and (step - 1) - stamp[t, i] <= settings.fresh_steps:
                    fresh = True
            if on_map:
                x, y, h = rendezvous_move_map(
                    x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side, fresh,
                    0.5 * team.comm_radius[i], settings.meet_x, settings.meet_y, occupied,
                    clearance, resolution, guide,
                )  # fmt: skip
            else:
                x, y, h = rendezvous_move(
                    x, y, h, turns[row, i], team.speed[i], kick, settings.dt, side, fresh,
                    0.5 * team.comm_radius[i], settings.meet_x, settings.meet_y,
                )  # fmt: skip
        team.pos[i, 0] = x
        team.pos[i, 1] = y
        team.heading[i] = h


CONTAINERS = (Settings, Team, Targets, Estimates, Draws, Workspace, Accumulators, ContactLog)
"""The kernels' containers, in the order they take their fields."""

_ENDS = tuple(itertools.accumulate(len(container._fields) for container in CONTAINERS))
(_SETTINGS, _TEAM, _TARGETS, _ESTIMATES, _DRAWS, _WORK, _ACC, _CONTACTS) = _ENDS


@njit(inline="always")
def _containers(parts):
    """The eight containers of :data:`CONTAINERS` again, from their fields in a row."""
    return (
        Settings(*parts[0:_SETTINGS]),
        Team(*parts[_SETTINGS:_TEAM]),
        Targets(*parts[_TEAM:_TARGETS]),
        Estimates(*parts[_TARGETS:_ESTIMATES]),
        Draws(*parts[_ESTIMATES:_DRAWS]),
        Workspace(*parts[_DRAWS:_WORK]),
        Accumulators(*parts[_WORK:_ACC]),
        ContactLog(*parts[_ACC:_CONTACTS]),
    )


def kernel_arguments(settings, team, targets, estimates, draws, work, acc, contacts) -> tuple:
    """The containers' fields in a row, as the kernels take them after ``first_step``,
    ``last_step`` and ``block_start`` (the order of :data:`CONTAINERS`). Numba types a
    tuple argument field by field at every call, about 12 us for a run's eight
    containers, and a plain argument from a table: a kernel therefore takes the fields
    and makes its containers again (:func:`_containers`), in compiled code."""
    return (*settings, *team, *targets, *estimates, *draws, *work, *acc, *contacts)


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps(first_step, last_step, block_start, *parts):
    """Advance a run of the paper's model through steps ``first_step .. last_step``
    (inclusive), with the lean pair loop.

    ``block_start`` is the step whose draws are row 0 of ``draws.turns`` and
    ``draws.observation``. ``parts`` are the fields of the containers of
    :mod:`kinetrack.engine.state` in a row (:func:`kernel_arguments`); ``acc`` is
    :class:`kinetrack.metrics.Accumulators`. Returns ``STATUS_OK``, ``STATUS_ESCAPED``
    or ``STATUS_LOG_FULL`` (the run must then be restarted).
    """
    settings, team, targets, estimates, draws, work, acc, contacts = _containers(parts)
    return _advance(
        False, False, False, first_step, last_step, block_start, settings, team, targets, estimates,
        draws, work, acc, contacts,
    )  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps_options(first_step, last_step, block_start, *parts):
    """:func:`run_steps` for a run with engine options
    (:func:`~kinetrack.engine.plan.plan_run`) and no map, with the general pair loop."""
    settings, team, targets, estimates, draws, work, acc, contacts = _containers(parts)
    return _advance(
        True, False, False, first_step, last_step, block_start, settings, team, targets, estimates,
        draws, work, acc, contacts,
    )  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps_map(first_step, last_step, block_start, *parts):
    """:func:`run_steps_options` on a map: movers reflect off obstacles, and with
    ``line_of_sight`` links and fixes need a clear line."""
    settings, team, targets, estimates, draws, work, acc, contacts = _containers(parts)
    return _advance(
        True, True, False, first_step, last_step, block_start, settings, team, targets, estimates,
        draws, work, acc, contacts,
    )  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps_sorted(first_step, last_step, block_start, *parts):
    """:func:`run_steps` for robots kept in cell order (:mod:`kinetrack.engine.storage`):
    pairs are found on the last sort's cells while no robot can have moved more than
    half the skin since, on a cell list built afresh otherwise."""
    settings, team, targets, estimates, draws, work, acc, contacts = _containers(parts)
    return _advance(
        False, False, True, first_step, last_step, block_start, settings, team, targets, estimates,
        draws, work, acc, contacts,
    )  # fmt: skip


@njit(error_model="numpy", inline="always")
def _advance(
    general, on_map, cell_ordered, first_step, last_step, block_start, settings, team, targets,
    estimates, draws, work, acc, contacts,
):  # fmt: skip
    """The body of the four kernels; ``general``, ``on_map`` and ``cell_ordered`` are
    constants at each (inlined) call, so each kernel is compiled with only the code it
    runs. One kernel holding both pair loops, chosen at run time, made every option 20-60%
    slower, and the map's code in the options kernel another 5-10% (the compiler
    optimises a smaller body better).

    The steps of the paper's model are handed the arrays they touch, unpacked here once
    per block: a function that takes a container costs numba about 200 ns a call
    (reference counts of every array in it), which would double the cost of a small team.
    The options' steps (pair search, contacts) take the containers: measured, the call
    is under 1% of their step.
    """
    pos = team.pos
    prev_pos = team.prev_pos
    heading = team.heading
    speed = team.speed
    sense_radius = team.sense_radius
    comm_radius = team.comm_radius
    robot_id = team.robot_id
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
    positions = acc.positions
    prior_values = acc.prior_values
    by_prior = acc.by_prior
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
    occupied = work.occupied
    clearance = work.clearance
    drift = work.drift
    searches = work.searches
    sight = on_map and settings.line_of_sight  # constant False off the map kernel
    failing = general and settings.failures  # constant False in the paper's kernels
    fail_step = team.fail_step
    map_resolution = settings.map_resolution
    n = pos.shape[0]
    motion = settings.team_motion
    need_series = series.shape[0] > 0
    tracing = positions.shape[0] > 0
    protocol = settings.protocol
    max_radius = settings.comm_radius
    cells_per_side = settings.cells_per_side
    logging = contacts.start.shape[0] > 0
    breakdown = by_group.shape[0] + hop_counts.shape[0] > 0
    other_priors = by_prior.shape[0] > 0
    stamp_0, source_0, best_0 = stamp[0], source[0], best[0]  # target 0's rows, for the lean loop
    status = STATUS_OK
    limited = settings.bandwidth > 0 and settings.bandwidth < stamp.shape[0]
    walk_sorted = cell_ordered and motion == ROBOT_CRW  # turns by robot id, one pass
    # the pair search may be skipped before the window, and the paper's kernel may search
    # a small team's pairs without cells (plan.py)
    by_freshness = not cell_ordered and settings.by_freshness
    every_pair = not general and not cell_ordered and settings.every_pair
    stamp_order = work.stamp_order
    for k in range(first_step, last_step + 1):
        row = k - block_start
        in_window = k >= settings.window_first
        counting = in_window and settings.count_pairs  # else given, from the same motion
        if not walk_sorted:
            for i in range(n):
                prev_pos[i, 0] = pos[i, 0]
                prev_pos[i, 1] = pos[i, 1]
        # 1. move
        if walk_sorted:
            status = walk_in_cell_order(
                pos, prev_pos, heading, turns[row], robot_id, work.turn_row, speed,
                settings.turn_noise, settings.dt, settings.side, drift,
            )  # fmt: skip
            if status != STATUS_OK:
                return status
        elif motion == ROBOT_CRW and on_map:
            crw_step_map(
                pos, heading, turns[row], speed, settings.turn_noise, settings.dt, settings.side,
                occupied, clearance, map_resolution,
            )  # fmt: skip
        elif motion == ROBOT_CRW:
            crw_step(
                pos, heading, turns[row], speed, settings.turn_noise, settings.dt, settings.side
            )
        elif motion == ROBOT_REPLAY:
            replay_positions(pos, draws.replay, row, robot_id)
        elif motion == ROBOT_LAWNMOWER and on_map:
            route_positions(
                pos, k * settings.dt, speed, robot_id, work.route_points, work.route_arc,
                work.route_first,
            )  # fmt: skip
        elif motion == ROBOT_LAWNMOWER:
            lawnmower_positions(
                pos, k * settings.dt, team.lane_axis, team.lane_offset, team.lane_forward,
                team.lane_count, team.lane_phase, speed, settings.side, sense_radius,
            )  # fmt: skip
        else:
            move_mixed(k, row, settings, team, estimates, draws, work)
        working = n
        if failing:
            working = stop_failed(k, pos, prev_pos, fail_step)
        if cell_ordered and not walk_sorted:
            status = track_drift(pos, prev_pos, settings.side, drift)
            if status != STATUS_OK:
                return status
        if tracing:
            for i in range(n):
                positions[k, robot_id[i], 0] = pos[i, 0]
                positions[k, robot_id[i], 1] = pos[i, 1]
        # 2. sense
        obs_row = observation[row if settings.obs_noise > 0.0 else 0]
        sense(
            pos, sense_radius, targets_pos, targets_vel, k, value, stamp, hops, obs_row,
            settings.obs_noise, settings.side, sight, occupied, map_resolution, failing,
            fail_step,
        )  # fmt: skip
        # 3. exchange (and neighbour counts, onsets and contacts: the same pair search)
        if logging:
            close_contacts(k, settings, team, contacts)
        if by_freshness and not counting and protocol == PAIRWISE:
            for t in range(stamp.shape[0]):
                status = choose_by_freshness(
                    pos, settings.side, max_radius, stamp[t], source[t], stamp_order[t]
                )
                if status != STATUS_OK:
                    return status
        elif counting or protocol == PAIRWISE or protocol == FLOOD or logging:
            in_place = cell_ordered and 2.0 * drift[0] <= settings.skin
            if not in_place and not every_pair:
                status = build_cells(
                    pos, settings.side, settings.cell_size, settings.cells_per_side,
                    comm_radius, cell_start, cell_robots, sorted_pos, sorted_cell,
                    sorted_comm,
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
                    step=k,
                    settings=settings,
                    team=team,
                    estimates=estimates,
                    work=work,
                    contacts=contacts,
                    count_onsets=counting,
                    initial=False,
                    sight=sight,
                )
            elif in_place:  # the sort's cells still hold every pair (engine/storage.py)
                searches[SEARCH_IN_PLACE] += 1
                pairs, onsets = visit_pairs_sorted(
                    prev_pos, max_radius, cells_per_side, cell_start, sorted_cell, pos,
                    robot_id, protocol, stamp_0, source_0, best_0, parent, counting,
                )  # fmt: skip
            elif cell_ordered:  # the sort's cells are gone until the next sort
                searches[SEARCH_FRESH] += 1
                drift[0] = math.inf
                pairs, onsets = visit_pairs_fresh(
                    prev_pos, max_radius, cells_per_side, cell_start, cell_robots,
                    sorted_pos, sorted_cell, robot_id, protocol, stamp_0, source_0, best_0,
                    parent, counting,
                )  # fmt: skip
            elif every_pair:  # a small team: no cells
                pairs, onsets, status = visit_every_pair(
                    pos, prev_pos, settings.side, max_radius, protocol, stamp_0, source_0,
                    best_0, parent, counting,
                )  # fmt: skip
            else:
                pairs, onsets = visit_pairs_lean(
                    prev_pos, max_radius, cells_per_side, cell_start, cell_robots,
                    sorted_pos, sorted_cell, protocol, stamp_0, source_0, best_0, parent,
                    counting,
                )  # fmt: skip
            if status != STATUS_OK:
                return status
            if counting:
                total[ACC_PAIRS] += pairs
                total[ACC_ONSETS] += onsets
            if counting and failing and working > 0:  # the step's means (metrics.py)
                total[ACC_MEAN_NEIGHBORS] += 2.0 * pairs / working
                total[ACC_MEAN_ONSETS] += 2.0 * onsets / working
        if protocol == FLOOD:
            for i in range(n):
                group_robot[i] = _find(parent, i)
            for i in range(n):
                parent[i] = group_robot[i]
        elif protocol == ORACLE:
            oracle_groups(k, parent, failing, fail_step)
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
                total, by_target, series, in_window, failing, fail_step,
            )  # fmt: skip
            if in_window and breakdown:
                measure_breakdown(
                    k, value, stamp, hops, targets_pos, group, settings.estimator,
                    settings.side, settings.d_max, settings.uninformed_error, settings.dt,
                    by_group, hop_counts, failing, fail_step,
                )  # fmt: skip
            if in_window and other_priors:
                measure_priors(
                    k, value, stamp, prior_values, targets_pos, settings.estimator,
                    settings.side, settings.d_max, settings.dt, by_prior,
                )  # fmt: skip
    return STATUS_OK
