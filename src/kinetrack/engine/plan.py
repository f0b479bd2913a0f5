"""The kernel plan: one frozen decision of how a run is stepped.

:func:`plan_run` reads a scenario once and decides which compiled kernel runs it, whether
the robots are kept in cell order, whether they draw turn noise, and the neighbour grid
(cells and skin). :class:`~kinetrack.engine.run.Run`, its ``advance``, the warm-up of
:func:`~kinetrack.engine.simulate.simulate`, the replay of robots that come and go and the
memory estimate (:func:`run_bytes`) all read the plan; nothing else decides. The plan
loads no numba (the kernels load with the first run stepped), so a process that only
checks a study's memory or finds its store complete never compiles or loads them.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from kinetrack.codes import (
    MIXED_MOTION,
    ROBOT_REPLAY,
    WALKING_MOTIONS,
    RobotMotionCode,
    code,
)
from kinetrack.config import Scenario
from kinetrack.engine.fields import robot_bytes
from kinetrack.engine.memo import ScenarioMemo
from kinetrack.memory import (
    BYTES_PER_CONTACT,
    BYTES_PER_RECORD,
    BYTES_PER_SERIES_ROW,
    BYTES_PER_SERIES_STEP,
    BYTES_PER_TARGET_STEP,
    NOISE_DRAWS_PER_BLOCK,
    require_memory,
)

SORT_THRESHOLD = 1 << 18  # robots from which the engine keeps them in cell order
SORT_EVERY = 8  # steps between sorts, at most
SKIN_SHARE = 0.35  # the skin is at most this share of r_c

SKIN_IN_HAND = 0.99
"""Share of the skin the kernel may use: 1% in hand against rounding."""

FRESHNESS_TEAM = 40
"""Teams of at most this many robots make their pairwise choices before the window by
freshness (:func:`~kinetrack.engine.pairs.choose_by_freshness`): a robot's walk is at
most N long, shorter than a pair search's fixed cost."""

FRESHNESS_DISKS = 20.0
"""Larger teams do so too while the arena holds at most this many communication disks
(``L^2 <= FRESHNESS_DISKS pi r_c^2``): a fresher robot is then found within about as many
steps of the walk, where the pair search visits about ``N pi r_c^2 / L^2`` pairs per robot."""

FRESHNESS_MAX_TEAM = 1024
"""...and at most this many robots: the walk's sort is quadratic at worst."""

EVERY_PAIR_TEAM = 20
"""Teams of at most this many robots test every pair
(:func:`~kinetrack.engine.pairs.visit_every_pair`) rather than build the cell list."""


class Kernel(enum.Enum):
    """The compiled kernels of :mod:`kinetrack.engine.kernels`, by what they run."""

    LEAN = "run_steps"  # the paper's model, robots by id
    SORTED = "run_steps_sorted"  # the paper's model, robots kept in cell order
    OPTIONS = "run_steps_options"  # any engine option, no map
    MAP = "run_steps_map"  # a map (any options)

    @property
    def function(self):
        """The compiled kernel."""
        from kinetrack.engine import kernels  # numba loads with the first run stepped

        return getattr(kernels, self.value)


@dataclass(frozen=True)
class KernelPlan:
    """How one run is stepped.

    kernel : which compiled kernel
    team_motion : the motion code every robot shares, ``MIXED_MOTION`` or ``ROBOT_REPLAY``
    turning : robots draw heading noise (docs/model.md section 8, stream 1)
    sorting : robots are kept in cell order (``N >= SORT_THRESHOLD``, simulated motion)
    turns_by_id : a team of walkers stepped by ``walk_in_cell_order`` reads its turn draws
        by robot id, not by slot
    failures : some robot may fail (``failure_rate > 0``)
    cells_per_side, cell_size : the neighbour grid (cell side [m])
    skin : extra cell width [m] the kernel may use for robots kept in cell order (0 else)
    by_freshness : the pairwise choices before the window are made without a pair search
        (:func:`freshness_pays`, :func:`geometric_exchange`; the same choices, for speed
        alone)
    every_pair : the paper's kernel tests every pair of a small team, without cells
        (:data:`EVERY_PAIR_TEAM`; the same pairs, for speed alone)
    """

    kernel: Kernel
    team_motion: int
    turning: bool
    sorting: bool
    turns_by_id: bool
    failures: bool
    cells_per_side: int
    cell_size: float
    skin: float
    by_freshness: bool = False
    every_pair: bool = False

    @property
    def in_place(self) -> bool:
        """The pair search reads the sort's cells in place (:mod:`.storage`)."""
        return self.kernel is Kernel.SORTED

    @property
    def general(self) -> bool:
        """The general pair loop runs (an option or a map is on)."""
        return self.kernel in (Kernel.OPTIONS, Kernel.MAP)


def grid_shape(
    scenario: Scenario, skin: float = 0.0, n_robots: int | None = None
) -> tuple[int, float]:
    """Cells per side and cell side [m] of the neighbour grid: cells no smaller than the
    largest r_c (plus ``skin`` [m], for robots kept in cell order), and no more than about
    ``4 N`` of them (a sparse team needs few cells); ``n_robots``: for N other than the
    scenario's (the robots present in a replay)."""
    n = scenario.n_robots if n_robots is None else n_robots
    by_radius = int(math.floor(scenario.arena_side / (scenario.max_comm_radius + skin)))
    by_count = int(math.ceil(2.0 * math.sqrt(max(n, 1))))
    per_side = max(1, min(by_radius, by_count))
    return per_side, scenario.arena_side / per_side


def skin_width(scenario: Scenario) -> float:
    """The grid's extra cell width [m] for cell-ordered storage
    (:mod:`~kinetrack.engine.storage`): room for every robot to move for
    :data:`SORT_EVERY` steps at its speed on either side of a pair, at most
    :data:`SKIN_SHARE` of the smallest r_c (faster teams sort more often)."""
    fastest = max(g.robot_speed for g in scenario.team_groups)
    smallest = min(g.comm_radius for g in scenario.team_groups)
    return min(2.0 * SORT_EVERY * fastest * scenario.dt, SKIN_SHARE * smallest)


def team_motion_code(scenario: Scenario) -> int:
    """The motion code all robots share, or ``MIXED_MOTION``."""
    motions = {g.robot_motion for g in scenario.team_groups}
    return code(RobotMotionCode, motions.pop()) if len(motions) == 1 else MIXED_MOTION


def plan_run(
    scenario: Scenario,
    n_targets: int | None = None,
    contacts: int = 0,
    replay: bool = False,
    n_robots: int | None = None,
) -> KernelPlan:
    """The plan of a run of ``scenario`` (with ``n_targets`` targets, a contact log of
    ``contacts`` entries, over logged motion when ``replay``, of ``n_robots`` robots when
    other than the scenario's: a replay's robots present).

    The options' kernel runs when radii differ, links are lossy, contacts are logged,
    there are several targets or robots that fail; the map's kernel when there is a
    map. Only the paper's model keeps large teams in cell order in place.
    """
    k = scenario.n_targets if n_targets is None else n_targets
    n = scenario.n_robots if n_robots is None else n_robots
    key = (k, contacts > 0, replay, n, SORT_THRESHOLD)  # a study's runs share their plan
    return _PLANS.get(scenario, key, lambda: _plan(scenario, *key))


PLANS_KEPT = 256
"""Plans :func:`plan_run` remembers, by scenario object (the most recently used)."""
_PLANS = ScenarioMemo(PLANS_KEPT)


def _plan(
    scenario: Scenario, k: int, logging: bool, replay: bool, n: int, sort_threshold: int
) -> KernelPlan:
    """:func:`plan_run`'s decision."""
    groups = scenario.team_groups
    failures = not replay and scenario.may_fail
    options = (
        len({g.comm_radius for g in groups}) > 1
        or scenario.link_success < 1.0
        or logging
        or k > 1
        or failures
    )
    sorting = not replay and n >= sort_threshold
    if scenario.occupancy is not None:
        kernel = Kernel.MAP
    elif options:
        kernel = Kernel.OPTIONS
    else:
        kernel = Kernel.SORTED if sorting else Kernel.LEAN
    motion = ROBOT_REPLAY if replay else team_motion_code(scenario)
    skin = skin_width(scenario) if kernel is Kernel.SORTED else 0.0
    per_side, cell_size = grid_shape(scenario, skin, n)
    by_freshness = (
        scenario.protocol == "pairwise"
        and k == 1  # a walk per target costs more than one search for them all
        and not sorting
        and not (options and not geometric_exchange(scenario, logging, failures))
        and not (scenario.occupancy is not None and scenario.line_of_sight)
        and freshness_pays(scenario, n)
    )
    return KernelPlan(
        kernel=kernel,
        team_motion=motion,
        turning=not replay and any(g.robot_motion in WALKING_MOTIONS for g in groups),
        sorting=sorting,
        turns_by_id=kernel is Kernel.SORTED and motion == RobotMotionCode.CRW,
        failures=failures,
        cells_per_side=per_side,
        cell_size=cell_size,
        skin=SKIN_IN_HAND * skin,
        by_freshness=by_freshness,
        every_pair=kernel is Kernel.LEAN and n <= EVERY_PAIR_TEAM,
    )


def motion_replayable(scenario: Scenario) -> bool:
    """Whether the runs of one seed key under other protocols may replay the motion of a
    run of ``scenario`` and take its window's pair and onset counts
    (:func:`~kinetrack.engine.simulate.simulate_protocols`): a run of the paper's kernel
    (so one radius, every link working, no failures, no map, one target, robots by id),
    robots whose paths do not depend on what they know (no rendezvous), and a record of
    the positions no larger than one block of draws."""
    positions = 2 * (scenario.n_steps + 1) * scenario.n_robots
    return (
        plan_run(scenario).kernel is Kernel.LEAN
        and all(group.robot_motion != "rendezvous" for group in scenario.team_groups)
        and positions <= NOISE_DRAWS_PER_BLOCK
    )


def priors_alongside(scenario: Scenario) -> str | None:
    """Why a run of ``scenario`` cannot also be measured under the other priors
    (:func:`~kinetrack.metrics.measure_priors`), or None where it can.

    It can when its robots start uninformed, when their paths do not depend on what they
    know (no rendezvous: a prior stamped 0 would count as fresh), and when its
    measurement is the team's pooled sums alone, in robot order: one target, no groups,
    no robot that fails, robots stored by id (fewer than ``SORT_THRESHOLD``)."""
    if scenario.prior != "uninformed":
        return f"its robots start {scenario.prior}, not uninformed"
    if any(group.robot_motion == "rendezvous" for group in scenario.team_groups):
        return "rendezvous robots move by what they know"
    if scenario.n_targets != 1:
        return "it has several targets"
    if scenario.groups is not None:
        return "it has robot groups"
    if scenario.may_fail:
        return "its robots may fail"
    if scenario.n_robots >= SORT_THRESHOLD:
        return "its robots are kept in cell order"
    return None


def geometric_exchange(scenario: Scenario, logging: bool, failures: bool) -> bool:
    """Whether a run of the options' kernel exchanges exactly over the pairs within one
    r_c, so that its choices may be made by freshness: one radius, every link working, no
    contact log (its pairs are logged every step) and no robot that fails. (Several
    targets, a bandwidth and groups of one radius would be exact too: the choices are
    per target, and the bandwidth is applied to them afterwards; the plan walks for one
    target only, as one walk per target costs more than a pair search for all.)"""
    return (
        len({g.comm_radius for g in scenario.team_groups}) == 1
        and scenario.link_success == 1.0
        and not logging
        and not failures
    )


def freshness_pays(scenario: Scenario, n_robots: int) -> bool:
    """Whether choosing by freshness is the faster way for a team of ``n_robots``
    (:data:`FRESHNESS_TEAM`, :data:`FRESHNESS_DISKS`, :data:`FRESHNESS_MAX_TEAM`; measured
    over the factorial's teams in ``docs/develop.md``)."""
    disks = scenario.area / (math.pi * scenario.max_comm_radius**2)
    return n_robots <= FRESHNESS_TEAM or (
        n_robots <= FRESHNESS_MAX_TEAM and disks <= FRESHNESS_DISKS
    )


NS_PER_ROBOT_STEP = 110.0  # cost model for time estimates (see benchmarks/)
NS_PER_PAIR = 14.0  # and per pair in range at a step (a crowded arena; measured on 2 cores)


def pairs_in_range(scenario: Scenario) -> float:
    """Expected pairs within the largest radio range at a step, ``N (N - 1) / 2`` times
    the share of the arena a disk of that radius covers (uniform robots, edges ignored):
    the exchange's work, which outgrows the robots' in a crowded arena."""
    n = scenario.n_robots
    reach = max(group.comm_radius for group in scenario.team_groups)
    return n * (n - 1) / 2 * min(1.0, math.pi * reach**2 / scenario.arena_side**2)


def run_seconds(scenario: Scenario, replicates: int, workers: int = 1) -> float:
    """Rough wall time [s] of ``replicates`` runs of ``scenario``: the robots' steps and
    the pairs in range at every step, replicates shared among ``workers``."""
    per_step = scenario.n_robots * NS_PER_ROBOT_STEP + pairs_in_range(scenario) * NS_PER_PAIR
    rounds = -(-replicates // max(1, min(workers, replicates)))
    return scenario.n_steps * per_step * 1e-9 * rounds


def run_bytes(
    scenario: Scenario, series: bool = False, contacts: int = 0, shared: bool = False
) -> int:
    """Estimated peak bytes of one run of ``scenario`` (with its series table and a
    contact log of ``contacts`` entries, if asked): the per-robot arrays its plan
    allocates (:func:`kinetrack.engine.fields.robot_bytes`), the targets' paths, a
    block of noise draws, the log and the series. ``shared``: the run is one of several
    protocols sharing their draws (:func:`~kinetrack.engine.simulate.simulate_protocols`),
    which also hold the shared team at t = 0 and the recorded motion. Worked out once
    per scenario object and arguments."""
    key = ("bytes", series, contacts, shared, SORT_THRESHOLD)  # the plan's, too
    return _PLANS.get(scenario, key, lambda: _run_bytes(scenario, series, contacts, shared))


def _run_bytes(scenario: Scenario, series: bool, contacts: int, shared: bool) -> int:
    """:func:`run_bytes`, worked out."""
    plan = plan_run(scenario, contacts=contacts)
    n, k, steps = scenario.n_robots, scenario.n_targets, scenario.n_steps
    block_rows = max(1, min(steps, NOISE_DRAWS_PER_BLOCK // n))
    noise = 8 * block_rows * n * (1 + (2 * k if scenario.obs_noise > 0 else 0))
    per_robot = robot_bytes(k, groups=scenario.groups is not None, sorting=plan.sorting)
    total = per_robot * n + k * BYTES_PER_TARGET_STEP * (steps + 1) + noise
    total += BYTES_PER_CONTACT * contacts
    if shared:
        total += per_robot * n + (16 * (steps + 1) * n if motion_replayable(scenario) else 0)
    if series:
        total += (BYTES_PER_SERIES_STEP + BYTES_PER_SERIES_ROW) * steps
    return total


def check_simulation(
    scenario: Scenario, replicates: int, workers: int, series: bool = False
) -> None:
    """Refuse a :func:`~kinetrack.engine.simulate.simulate` call that cannot fit."""
    concurrent = run_bytes(scenario) * max(1, min(workers, replicates))
    kept = replicates * BYTES_PER_RECORD
    if series:
        kept += replicates * (BYTES_PER_SERIES_STEP + BYTES_PER_SERIES_ROW) * scenario.n_steps
    require_memory(
        f"a simulation of {replicates} replicates of N = {scenario.n_robots} robots over "
        f"{scenario.n_steps} steps",
        concurrent + kept,
        "use fewer robots, steps or replicates",
    )
