"""The engine's state: a few typed containers of arrays, with shapes and units.

Each container is a ``NamedTuple`` of numpy arrays and scalars, which numba compiles
as a struct, so the kernels take ``(settings, team, targets, estimates, draws, work,
acc, contacts)`` rather than dozens of positional arrays. N robots, K targets, G groups.

Robots are stored in *slots*. ``team.robot_id[slot]`` is the robot in a slot; for teams
below :data:`kinetrack.engine.plan.SORT_THRESHOLD` robots the slots are the ids, above
it the engine keeps the slots in cell order (:mod:`kinetrack.engine.storage`) so that the
pair search reads nearby memory. Results never depend on the storage order except through the
rounding of the error sums, which are added in slot order.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from kinetrack.codes import WALKING_MOTIONS
from kinetrack.config import Scenario
from kinetrack.engine.fields import (
    ESTIMATE_FIELDS,
    NEVER,
    TEAM_FIELDS,
    WORKSPACE_FIELDS,
    group_values,
    needed,
)
from kinetrack.engine.memo import fresh_arrays
from kinetrack.models.motion import (
    ROBOT_LAWNMOWER,
    lawnmower_cycle_length,
    lawnmower_positions,
)
from kinetrack.models.routes import meeting_guide, mower_routes
from kinetrack.random import RunStreams


class Settings(NamedTuple):
    """Scalars of one run: model options as kernel codes, and the grid.

    protocol, estimator : option codes (models/exchange.py, models/estimator.py)
    team_motion : motion code shared by all robots, or ``MIXED_MOTION``
    side, d_max : arena side L and diagonal [m]; dt [s]; turn_noise [rad/sqrt(s)]
    uninformed_error : [d_max]; obs_noise : [m]
    fresh_steps : largest fresh age [steps]; window_first : first window step
    cell_size [m], cells_per_side : neighbour grid
    uniform_comm : every robot has the same r_c; comm_radius : that r_c [m]
    link_success : p; link_key : uint64 hash key of the run
    bandwidth : estimates a robot may receive per step, 0 for unlimited
    meet_x, meet_y : rendezvous point [m]
    sorted_storage : robots are kept in cell order (slots are not ids)
    has_map : there are obstacles (``Workspace.occupied``); line_of_sight : links and
    sensing need a clear line; map_resolution : the map's cell side [m]
    skin : extra cell width [m] for robots kept in cell order (0 otherwise)
    failures : some robot may fail (``Team.fail_step``); a robot works at step ``k``
    while ``k < fail_step``
    by_freshness : the pairwise choices of the steps before the window are made by
    :func:`~kinetrack.engine.pairs.choose_by_freshness`, target by target, without a pair
    search
    (the same choices; :func:`~kinetrack.engine.plan.plan_run` decides, for speed alone)
    every_pair : the paper's kernel finds the pairs of a small team by testing every pair
    (:func:`~kinetrack.engine.pairs.visit_every_pair`), without the cell list
    count_pairs : the window's pair and onset counts are counted; false: they are given
    (``Accumulators.total`` starts with those of a run over the same motion,
    :func:`~kinetrack.engine.simulate.simulate_protocols`), and a protocol that needs
    no pairs then searches none
    """

    protocol: int
    estimator: int
    team_motion: int
    side: float
    d_max: float
    dt: float
    turn_noise: float
    uninformed_error: float
    obs_noise: float
    fresh_steps: int
    window_first: int
    cell_size: float
    cells_per_side: int
    uniform_comm: bool
    comm_radius: float
    link_success: float
    link_key: np.uint64
    bandwidth: int
    meet_x: float
    meet_y: float
    sorted_storage: bool
    has_map: bool = False
    line_of_sight: bool = False
    map_resolution: float = 1.0
    skin: float = 0.0
    failures: bool = False
    by_freshness: bool = False
    every_pair: bool = False
    count_pairs: bool = True


def _container(name: str, fields, doc: str):
    """A ``NamedTuple`` class of one array per field (numba compiles it as a struct)."""
    cls = NamedTuple(name, [(field.name, np.ndarray) for field in fields])
    cls.__module__ = __name__
    cls.__doc__ = doc + "\n\n" + "\n".join(f"{f.name} : {f.doc}" for f in fields)
    return cls


Team = _container(
    "Team",
    TEAM_FIELDS,
    "Per-robot arrays, (N,) or (N, 2), in slot order (declared in "
    ":data:`kinetrack.engine.fields.TEAM_FIELDS`).",
)


class Targets(NamedTuple):
    """Target paths: ``pos`` and ``vel`` (K, steps + 1, 2) [m, m/s] at steps 0..steps."""

    pos: np.ndarray
    vel: np.ndarray


Estimates = _container(
    "Estimates",
    ESTIMATE_FIELDS,
    "What each robot holds of each target, in slot order: value (K, N, 4), stamp and "
    "hops (K, N) int64, target-major so that each target's pass over the robots reads "
    "contiguous memory (declared in :data:`kinetrack.engine.fields.ESTIMATE_FIELDS`).",
)


class Draws(NamedTuple):
    """Noise of one block of steps, in slot order, and logged motion.

    turns : (B, N) standard normals (or (1, N) when no robot turns); by robot id for a
        team of walkers kept in cell order (``walk_in_cell_order``), else in slot order
    observation : (B, N, K, 2) standard normals (or (1, N, K, 2) without sensing noise)
    replay : (B, N, 2) the block's logged robot positions by robot id [m] (or (1, 1, 2))
    """

    turns: np.ndarray
    observation: np.ndarray
    replay: np.ndarray


class Workspace(NamedTuple):
    """Scratch arrays of the pair search and the exchange (contents undefined between
    steps, but for those kept, below). Cell list: ``cell_start`` (cells + 1,),
    ``cell_robots`` (N,), ``sorted_pos`` (N, 2), ``sorted_cell`` (N,), ``sorted_comm`` (N,)
    r_c in cell order; exchange: ``source``/``best`` (K, N),
    ``parent``/``group_stamp``/``group_robot`` (N,), ``gathered`` (N K, 4),
    ``gathered_stamp``/``changed`` (N K, 2), ``gains`` (K,); ``occupied`` (rows, cols) the
    map's grid and ``clearance`` (rows, cols) its cells' clearance [m]
    (:attr:`kinetrack.maps.OccupancyMap.clearance`), (0, 0) without a map (they never
    change); ``route_points`` (M, 2), ``route_arc`` (M,) and ``route_first`` (N + 1,) the
    lawnmower routes on a map by robot id (:func:`kinetrack.models.routes.mower_routes`),
    and ``guide`` (rows * cols,) the next cell towards the rendezvous point
    (:func:`kinetrack.models.routes.meeting_guide`), empty when unused; ``turn_row`` (N,)
    a step's turn draws in slot order for robots kept in cell order ((0,) otherwise).

    Kept across steps: ``drift`` (1,), how far any robot may have moved since the last
    sort into cell order [m], ``searches`` (2,), the steps whose pairs were found on
    the sort's cells and on cells built afresh (:mod:`kinetrack.engine.storage`), and
    ``stamp_order`` (K, N), the robots by freshness of their estimate of each target
    (:func:`~kinetrack.engine.pairs.choose_by_freshness`; any permutation is valid, the
    last step's makes its sort cheap). With
    robots in cell order, ``cell_start`` and ``sorted_cell`` hold the sort's cells until
    a step builds them afresh.
    """

    cell_start: np.ndarray
    cell_robots: np.ndarray
    sorted_pos: np.ndarray
    sorted_cell: np.ndarray
    sorted_comm: np.ndarray
    source: np.ndarray
    best: np.ndarray
    parent: np.ndarray
    group_stamp: np.ndarray
    group_robot: np.ndarray
    gathered: np.ndarray
    gathered_stamp: np.ndarray
    changed: np.ndarray
    gains: np.ndarray
    occupied: np.ndarray
    clearance: np.ndarray
    route_points: np.ndarray
    route_arc: np.ndarray
    route_first: np.ndarray
    guide: np.ndarray
    drift: np.ndarray
    searches: np.ndarray
    turn_row: np.ndarray
    stamp_order: np.ndarray


class ContactLog(NamedTuple):
    """Contacts (maximal runs of steps within range) of every pair, when logged.

    robots : (C, 2) int64 robot ids, lower first; start, end : (C,) int64 steps (``end``
    is the first step out of range, -1 while open); open : (C,) int64 indices of open
    contacts; sizes : (2,) int64, contacts logged and contacts open. ``C`` is the
    capacity (0 when not logging); a full log stops the kernel with ``STATUS_LOG_FULL``.
    """

    robots: np.ndarray
    start: np.ndarray
    end: np.ndarray
    open: np.ndarray
    sizes: np.ndarray

    @classmethod
    def empty(cls, capacity: int) -> ContactLog:
        """A log with room for ``capacity`` contacts (0: not logging; never written)."""
        if capacity == 0:
            return NO_CONTACTS
        ints = lambda *shape: np.full(shape, -1, dtype=np.int64)  # noqa: E731
        return cls(ints(capacity, 2), ints(capacity), ints(capacity), ints(capacity), ints(2) * 0)


NO_CONTACTS = ContactLog(*(np.zeros(shape, dtype=np.int64) for shape in ((0, 2), 0, 0, 0, 2)))


def _group_arrays(scenario: Scenario) -> dict[str, np.ndarray]:
    """The team's arrays but its positions: at their defaults (no robot fails), those a
    group sets (speed, radii, motion) group by group and the group index, robots
    numbered group by group, and each robot in the slot of its id (new arrays, from the
    scenario's blank: :func:`~kinetrack.engine.memo.fresh_arrays`)."""
    return fresh_arrays(
        scenario, ("team",), scenario.n_robots, lambda: _build_group_arrays(scenario)
    )


def _build_group_arrays(scenario: Scenario) -> dict[str, np.ndarray]:
    """:func:`_group_arrays`, built field by field."""
    n = scenario.n_robots
    drawn = ("pos", "prev_pos")  # initial_team's
    arrays = {field.name: field.allocate(n) for field in TEAM_FIELDS if field.name not in drawn}
    arrays["robot_id"] = np.arange(n, dtype=np.int64)
    arrays["slot_of"] = np.arange(n, dtype=np.int64)
    groups = scenario.team_groups
    counts = [g.count for g in groups]
    for field in TEAM_FIELDS:
        if field.group is None:
            continue
        if len(groups) == 1:  # one homogeneous team: the fast way to the same array
            encode = field.encode or (lambda value: value)
            arrays[field.name][:] = encode(getattr(groups[0], field.group))
        else:
            arrays[field.name] = group_values(field, groups, counts)
    if len(groups) > 1:
        arrays["group"] = np.repeat(np.arange(len(groups), dtype=np.int64), counts)
    return arrays


def initial_team(scenario: Scenario, streams: RunStreams) -> Team:
    """Draw the team at t = 0 (docs/model.md sections 1 and 2; draw order in random.py).

    Robots that walk (crw, rendezvous) draw positions then headings for all N robots;
    lawnmower robots draw axis, offset, direction and phase for all N; a mixed team draws
    both, each robot using its own. So a team of groups that are alike draws exactly what
    one group of their total does.
    """
    n = scenario.n_robots
    side = scenario.arena_side
    team = _group_arrays(scenario)
    motion = team["motion"]
    motions = {g.robot_motion for g in scenario.team_groups}
    rng = streams.robot_init
    if motions & WALKING_MOTIONS:
        grid = scenario.occupancy
        pos = rng.uniform(0.0, side, (n, 2)) if grid is None else grid.sample_free(rng, n)
        team["heading"] = rng.uniform(0.0, 2.0 * math.pi, n)
    else:
        pos = np.zeros((n, 2))
    if "lawnmower" in motions:
        spacing = 2.0 * team["sense_radius"]
        axis = team["lane_axis"] = rng.integers(0, 2, n).astype(np.int64, copy=False)
        radii = {g.sense_radius for g in scenario.team_groups}
        # One bound for every robot draws the same values as the array of it, 5x faster
        bound = min(2.0 * radii.pop(), side) if len(radii) == 1 else np.minimum(spacing, side)
        offset = team["lane_offset"] = rng.uniform(0.0, bound, n)
        forward = team["lane_forward"] = np.where(rng.integers(0, 2, n) == 1, 1, -1).astype(
            np.int64, copy=False
        )
        fraction = rng.random(n)
        count = team["lane_count"] = (np.floor((side - offset) / spacing) + 1).astype(np.int64)
        phase = team["lane_phase"] = fraction * lawnmower_cycle_length(count, side, spacing)
        mowed = np.empty((n, 2))
        lawnmower_positions(
            mowed, 0.0, axis, offset, forward, count, phase, team["speed"], side,
            team["sense_radius"],
        )  # fmt: skip
        # on a map, the engine puts them on their routes
        if motions == {"lawnmower"}:
            pos = mowed
        else:
            mowers = motion == ROBOT_LAWNMOWER
            pos[mowers] = mowed[mowers]
    team["pos"] = pos
    team["prev_pos"] = pos.copy()
    if scenario.may_fail:  # else no robot fails: fail_step stays NEVER
        team["fail_step"] = failure_steps(scenario, streams)
    return Team(**team)


def initial_estimates(scenario: Scenario, streams: RunStreams, targets: Targets) -> Estimates:
    """Each robot's prior of each target (docs/model.md section 3, ``prior``)."""
    n, k = scenario.n_robots, targets.pos.shape[0]
    held = fresh_arrays(
        scenario,
        ("estimates", k),
        n * k,
        lambda: {field.name: field.allocate(n, k) for field in ESTIMATE_FIELDS},
    )
    if scenario.prior != "uninformed":
        hold_prior(scenario.prior, scenario, streams, targets, held["value"])
        held["stamp"][:] = 0
    return Estimates(**held)


def hold_prior(
    prior: str, scenario: Scenario, streams: RunStreams, targets: Targets, value: np.ndarray
) -> None:
    """Write what every robot holds at t = 0 under ``prior`` (``briefed``: each target's
    true initial position and velocity; ``uniform``: a guess from the prior stream) into
    ``value`` (K, N, 4): x, y [m], vx, vy [m/s]."""
    n, k = scenario.n_robots, targets.pos.shape[0]
    if prior == "briefed":
        value[:, :, 0:2] = targets.pos[:, 0][:, None]
        value[:, :, 2:4] = targets.vel[:, 0][:, None]
    elif prior == "uniform":
        guesses = streams.prior.uniform(0.0, scenario.arena_side, (n, k, 2))
        value[:, :, 0:2] = guesses.transpose(1, 0, 2)


def failure_steps(scenario: Scenario, streams: RunStreams) -> np.ndarray:
    """Each robot's ``fail_step`` (N,) int64: the first step ``k`` with ``k dt >= T``,
    for a failure time ``T`` exponential at its group's ``failure_rate`` [1/s], drawn
    from the failure stream (:meth:`kinetrack.random.RunStreams.failure_times`); ``NEVER``
    for a robot whose rate is 0. No draw at all when no rate is above 0, so such runs
    see exactly the draws of a run without the option."""
    n = scenario.n_robots
    groups = scenario.team_groups
    if not scenario.may_fail:
        return np.full(n, NEVER, dtype=np.int64)
    rates = np.repeat([g.failure_rate for g in groups], [g.count for g in groups])
    times = streams.failure_times(rates)
    fail_step = np.full(n, NEVER, dtype=np.int64)
    failing = rates > 0.0
    steps = np.ceil(np.minimum(times[failing] / scenario.dt, 2.0**60))  # 2**60 < NEVER
    fail_step[failing] = steps.astype(np.int64)
    return fail_step


def workspace(
    scenario: Scenario,
    n_targets: int,
    cells_per_side: int,
    team: Team | None = None,
    sorting: bool = False,
    n_robots: int | None = None,
) -> Workspace:
    """Scratch arrays for a team of ``scenario.n_robots`` (or ``n_robots``) and
    ``n_targets`` targets, and the map's arrays (mower routes for ``team``, in id order);
    ``sorting``: the robots are kept in cell order."""
    n, k = scenario.n_robots if n_robots is None else n_robots, n_targets
    scratch = fresh_arrays(
        scenario,
        ("workspace", n, k, cells_per_side, sorting),
        n * k,
        lambda: _scratch(scenario, n, k, cells_per_side, sorting),
    )
    return Workspace(
        **scratch,
        occupied=(
            np.zeros((0, 0), dtype=np.bool_)
            if scenario.occupancy is None
            else np.ascontiguousarray(scenario.occupancy.occupied)
        ),
        clearance=(
            np.zeros((0, 0))
            if scenario.occupancy is None
            else np.ascontiguousarray(scenario.occupancy.clearance)
        ),
        **map_ways(scenario, team),
    )


def _scratch(
    scenario: Scenario, n: int, k: int, cells_per_side: int, sorting: bool
) -> dict[str, np.ndarray]:
    """The :class:`Workspace` arrays that a run writes, at their start."""
    ints = lambda *shape: np.zeros(shape, dtype=np.int64)  # noqa: E731
    scratch = {}
    for field in WORKSPACE_FIELDS:
        if not needed(field, groups=scenario.groups is not None, sorting=sorting):
            scratch[field.name] = np.empty(0, dtype=field.dtype)
        elif field.per_target and field.width > 1:  # gather lists: (N K, width)
            scratch[field.name] = field.allocate(n, k).reshape(n * k, field.width)
        else:
            scratch[field.name] = field.allocate(n, k)
    scratch["stamp_order"] = np.tile(np.arange(n, dtype=np.int64), (k, 1))  # permutations
    return {
        **scratch,
        "cell_start": ints(cells_per_side * cells_per_side + 1),
        "gains": ints(k),
        "drift": np.zeros(1),
        "searches": ints(2),
    }


def map_ways(scenario: Scenario, team: Team | None) -> dict[str, np.ndarray]:
    """The :class:`Workspace` arrays of routes on a map: mower routes and the rendezvous
    guide where a robot needs them, empty arrays otherwise."""
    grid = scenario.occupancy
    motions = {g.robot_motion for g in scenario.team_groups}
    ways = {
        "route_points": np.zeros((0, 2)),
        "route_arc": np.zeros(0),
        "route_first": np.zeros(1, dtype=np.int64),
        "guide": np.zeros(0, dtype=np.int64),
    }
    if grid is None:
        return ways
    if "lawnmower" in motions and team is not None:
        points, arc, first = mower_routes(grid, team, scenario.arena_side)
        ways.update(route_points=points, route_arc=arc, route_first=first)
    if "rendezvous" in motions:
        row, col = grid.cell_of(*scenario.meeting_point)
        goal = int(row) * grid.occupied.shape[1] + int(col)
        key = ("guide", goal)
        if key not in grid.memo:
            grid.memo[key] = meeting_guide(np.ascontiguousarray(grid.occupied), goal)
        ways["guide"] = grid.memo[key]
    return ways
