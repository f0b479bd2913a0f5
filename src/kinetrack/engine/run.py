"""One run's containers and draws, advanced by the compiled kernel block by block."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from kinetrack.codes import EstimatorCode, ProtocolCode, code
from kinetrack.config import Scenario
from kinetrack.engine.kernels import kernel_arguments
from kinetrack.engine.memo import ScenarioMemo, unwritten_arrays
from kinetrack.engine.noise import standard_normal
from kinetrack.engine.pairs import STATUS_ESCAPED, STATUS_LOG_FULL, build_cells, visit_pairs
from kinetrack.engine.plan import PLANS_KEPT, SORT_EVERY, KernelPlan, plan_run
from kinetrack.engine.state import (
    ContactLog,
    Draws,
    Settings,
    Targets,
    Team,
    hold_prior,
    initial_estimates,
    initial_team,
    workspace,
)
from kinetrack.engine.storage import Reorder
from kinetrack.engine.targets import target_trajectories
from kinetrack.errors import EngineError
from kinetrack.metric_names import SERIES_NAMES
from kinetrack.metrics import (
    ACC_ONSETS,
    ACC_PAIRS,
    ACC_SIZE,
    PRIOR_SUMS,
    Accumulators,
    fresh_steps,
    prior_metrics,
    summarize,
)
from kinetrack.random import RunStreams

if TYPE_CHECKING:
    import pandas as pd


class ContactLogFull(RuntimeError):
    """The contact log filled up; the run must be repeated with a larger one."""


@dataclass(frozen=True)
class Replay:
    """Logged trajectories to replay instead of simulated motion (``kinetrack tracks``).

    ``robot_pos`` (steps + 1, N, 2) and ``target_pos``/``target_vel`` (steps + 1, 2), in
    metres and m/s, sampled every ``dt`` from t = 0, inside ``[0, L]^2``.

    Examples
    --------
    Three robots parked in a row, and a target that stands still beside the first:

    >>> import numpy as np
    >>> from kinetrack import Replay
    >>> times = 11  # steps + 1
    >>> robots = np.broadcast_to([[10.0, 10.0], [18.0, 10.0], [26.0, 10.0]], (times, 3, 2))
    >>> replay = Replay(robots, np.tile([12.0, 10.0], (times, 1)), np.zeros((times, 2)))
    >>> replay.robot_pos.shape, replay.target_pos.shape
    ((11, 3, 2), (11, 2))
    """

    robot_pos: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray


@dataclass(frozen=True)
class TeamView:
    """The team after a step, by robot id: ``pos`` (N, 2) [m]; ``stamp`` (N,) the
    sensing step of each robot's estimate of target 0 (-1: none); ``stamps`` and ``hops``
    (N, K) for every target."""

    pos: np.ndarray
    stamp: np.ndarray
    stamps: np.ndarray
    hops: np.ndarray


class RunStart(NamedTuple):
    """What a run draws before its first step, from the streams of its seed key: the
    targets' paths, the team at t = 0 and, when the whole run is one block of draws,
    every step's heading noise.

    Runs of one seed key whose scenarios differ only in ``protocol`` draw all of this
    identically (the protocol draws nothing: :mod:`kinetrack.random`), so they may
    share one (:func:`~kinetrack.engine.simulate.simulate_protocols`). The kernel reads
    ``targets`` and ``turns`` and never writes them; each run steps a copy of ``team``.
    Where the robots' paths do not depend on what they know (no rendezvous robots), a
    first run may also record them (``motion``, ``pair_counts``), and the others replay
    them instead of walking again.

    targets : the K paths, (K, steps + 1, 2) [m] and [m/s]
    team : the team at t = 0, by robot id
    turns : (steps, N) standard normals of the ``robot_turn`` stream, or ``None`` (each
        run draws its own, block by block: a team without walkers, or a run longer than
        one block)
    motion : (steps + 1, N, 2) every robot's position at each step by robot id [m], from
        a run of these draws (``Accumulators.positions``), or ``None``: walk
    pair_counts : that run's window sums of pairs in range and of onsets, or ``None``.
        Given, a run starts its sums there and counts none itself (``count_pairs``):
        pairs and onsets are geometry, the same under every protocol over one motion
    """

    targets: Targets
    team: Team
    turns: np.ndarray | None
    motion: np.ndarray | None = None
    pair_counts: tuple[float, float] | None = None


def draw_start(scenario: Scenario, streams: RunStreams, block: int) -> RunStart:
    """The :class:`RunStart` of the run whose streams are ``streams``; ``block`` is the
    number of steps the run advances at a time (the turns are drawn whole only when one
    block holds the run, so memory stays bounded by one block's draws)."""
    targets = target_trajectories(scenario, streams)
    team = initial_team(scenario, streams)
    turns = None
    if plan_run(scenario).turning and scenario.n_steps <= block:
        turns = standard_normal(streams.robot_turn, (scenario.n_steps, scenario.n_robots))
    return RunStart(targets, team, turns)


def contact_capacity(scenario: Scenario) -> int:
    """A generous first guess of a run's number of contacts: pairs times (chance of being
    in range at t = 0 plus the lemma's onset rate at the fastest speed, over the run)."""
    groups = scenario.team_groups
    pairs = scenario.n_robots * (scenario.n_robots - 1) / 2
    radius = scenario.max_comm_radius
    speed = max(g.robot_speed for g in groups)
    start = min(1.0, math.pi * radius**2 / scenario.area)
    rate = 8.0 * speed * radius / (math.pi * scenario.area)
    return int(min(1.5 * pairs * (start + rate * scenario.duration) + 1024, 2**40))


def run_settings(scenario: Scenario, plan: KernelPlan) -> Settings:
    """The :class:`~kinetrack.engine.state.Settings` of a run of ``scenario`` under
    ``plan``, made once per scenario and plan: a run of lossy links sets its own
    ``link_key``, and one given its pair counts sets ``count_pairs`` false."""
    key = ("settings", id(plan))
    return _RUN_FACTS.get(scenario, key, lambda: (plan, _settings(scenario, plan)))[1]


def _settings(sc: Scenario, plan: KernelPlan) -> Settings:
    """:func:`run_settings`, made."""
    radii = {g.comm_radius for g in sc.team_groups}
    meet_x, meet_y = sc.meeting_point
    return Settings(
        protocol=code(ProtocolCode, sc.protocol),
        estimator=code(EstimatorCode, sc.estimator),
        team_motion=plan.team_motion,
        side=sc.arena_side,
        d_max=sc.d_max,
        dt=sc.dt,
        turn_noise=sc.turn_noise,
        uninformed_error=sc.uninformed_error,
        obs_noise=sc.obs_noise,
        # Ages never exceed n_steps, so a longer threshold is the same (and fits int64).
        fresh_steps=min(fresh_steps(sc.fresh_threshold, sc.dt), sc.n_steps + 1),
        window_first=sc.n_steps - sc.window_steps + 1,
        cell_size=plan.cell_size,
        cells_per_side=plan.cells_per_side,
        uniform_comm=len(radii) == 1,
        comm_radius=float(max(radii)),
        link_success=sc.link_success,
        link_key=np.uint64(0),
        bandwidth=sc.bandwidth or 0,
        meet_x=float(meet_x),
        meet_y=float(meet_y),
        sorted_storage=plan.sorting,
        has_map=sc.occupancy is not None,
        line_of_sight=sc.line_of_sight and sc.occupancy is not None,
        map_resolution=sc.occupancy.resolution if sc.occupancy is not None else 1.0,
        skin=plan.skin,
        failures=plan.failures,
        by_freshness=plan.by_freshness,
        every_pair=plan.every_pair,
        count_pairs=True,
    )


def _summary_facts(sc: Scenario, k: int) -> tuple:
    """What :func:`~kinetrack.metrics.summarize` reads of a scenario of ``k`` targets."""
    groups = tuple((g.name, g.count) for g in sc.groups) if sc.groups is not None else ()
    # d_max is the arena's diagonal without a map: given, staleness need not work it out
    return (sc.n_robots, sc.dt, sc.target_speed, sc.arena_side, sc.coverage, k, groups, sc.d_max)


_RUN_FACTS = ScenarioMemo(PLANS_KEPT)
"""A scenario's settings under each plan (each entry holds its plan, so that its id is
kept) and what its metrics read."""


@functools.cache
def _empty(shape: tuple[int, ...]) -> np.ndarray:
    """The zero-size float array of ``shape``, one for every run: no run can write it."""
    return np.zeros(shape)


def _zeros(*shape: int) -> np.ndarray:
    """``np.zeros(shape)``: a new array, or the shared one when it holds nothing."""
    return np.zeros(shape) if math.prod(shape) else _empty(shape)


class Run:
    """One run: its containers (:mod:`kinetrack.engine.state`) and draws.

    Used by :func:`~kinetrack.engine.simulate.simulate_run` (whole run) and
    :func:`~kinetrack.engine.simulate.iterate_run` (step by step); both consume the draw
    plan of :mod:`kinetrack.random` identically, so they agree exactly.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        condition: int,
        replicate: int,
        series: bool,
        replay: Replay | None = None,
        contacts: int = 0,
        hop_counts: bool = False,
        start: RunStart | None = None,
        record_motion: bool = False,
        priors: tuple[str, ...] = (),
    ) -> None:
        sc = self.scenario = scenario
        self.priors = priors  # measured alongside (priors_alongside says when it may be)
        self.streams = RunStreams.for_run(seed, condition, replicate)
        self._turns = None
        if start is not None:  # drawn from these streams already (draw_start)
            self.targets = start.targets
            self.team = Team(*(array.copy() for array in start.team))
            self._turns = start.turns
            if start.motion is not None:  # recorded by a run of the same draws
                replay = Replay(start.motion, start.targets.pos[0], start.targets.vel[0])
        elif replay is not None:
            self.targets = Targets(replay.target_pos[None], replay.target_vel[None])
            self.team = initial_team(sc, self.streams)
        else:
            self.targets = target_trajectories(sc, self.streams)
            self.team = initial_team(sc, self.streams)
        self.estimates = initial_estimates(sc, self.streams, self.targets)
        n, k = sc.n_robots, self.targets.pos.shape[0]
        plan = self.plan = plan_run(sc, k, contacts, replay is not None)
        replay_pos = no_replay = _zeros(1, 1, 2)
        if replay is not None:
            replay_pos = replay.robot_pos
            self.team.pos[:] = replay.robot_pos[0]
            self.team.prev_pos[:] = replay.robot_pos[0]
        self._sorted_at = 0
        self._reorder = Reorder() if plan.sorting else None
        self.settings = run_settings(sc, plan)
        if sc.link_success < 1.0:
            self.settings = self.settings._replace(link_key=self.streams.link_key())
        if start is not None and start.pair_counts is not None:
            self.settings = self.settings._replace(count_pairs=False)
        self.work = workspace(sc, k, plan.cells_per_side, self.team, plan.sorting)
        first = self.work.route_first
        if first.shape[0] > 1:  # mowers on a map start where their routes do
            mowing = np.flatnonzero(np.diff(first) > 0)
            self.team.pos[mowing] = self.work.route_points[first[mowing]]
            self.team.prev_pos[mowing] = self.team.pos[mowing]
        groups = len(sc.groups) if sc.groups is not None else 0
        self.acc = Accumulators(
            total=np.zeros(ACC_SIZE),
            by_target=_zeros(k if k > 1 else 0, 3),
            by_group=_zeros(groups, 4),
            hop_counts=_zeros(sc.n_steps + 1 if hop_counts else 0),
            series=_zeros(sc.n_steps if series else 0, len(SERIES_NAMES)),
            positions=_zeros(sc.n_steps + 1, n, 2) if record_motion else _zeros(0, 0, 2),
            prior_values=_zeros(len(priors), k, n, 4),
            by_prior=_zeros(len(priors), len(PRIOR_SUMS)),
        )
        for p, prior in enumerate(priors):  # uniform alone draws: the untouched prior stream
            hold_prior(prior, sc, self.streams, self.targets, self.acc.prior_values[p])
        if record_motion:
            self.acc.positions[0] = self.team.pos  # by robot id: not yet sorted
        if start is not None and start.pair_counts is not None:
            self.acc.total[ACC_PAIRS], self.acc.total[ACC_ONSETS] = start.pair_counts
        self.contacts = ContactLog.empty(contacts)
        self._draws = unwritten_arrays(  # the blank holds no run's logged motion
            sc, ("no draws", k), n * k, lambda: Draws(_zeros(1, n), _zeros(1, n, k, 2), no_replay)
        )._replace(replay=replay_pos)
        self.step = 0
        if contacts:
            self._open_initial_contacts()
        if plan.sorting:
            self._sort()

    def _build_cells(self) -> int:
        """Sort the robots into the neighbour grid now (see :func:`build_cells`)."""
        settings, work = self.settings, self.work
        return build_cells(
            self.team.pos, settings.side, settings.cell_size, settings.cells_per_side,
            self.team.comm_radius, work.cell_start, work.cell_robots, work.sorted_pos,
            work.sorted_cell, work.sorted_comm,
        )  # fmt: skip

    def _open_initial_contacts(self) -> None:
        """The pairs already in range at t = 0 open contacts that start then."""
        team, work, log = self.team, self.work, self.contacts
        status = self._build_cells()
        self._check(status, 0, 0)
        _, _, status = visit_pairs(
            step=0, settings=self.settings, team=team,
            estimates=self.estimates, work=work, contacts=log, count_onsets=False,
            initial=True, sight=False,
        )  # fmt: skip
        self._check(status, 0, 0)

    # ---- views -------------------------------------------------------------------------
    @property
    def target_pos(self) -> np.ndarray:
        """Target 0's positions at steps 0..steps, (steps + 1, 2) [m]."""
        return self.targets.pos[0]

    @property
    def target_vel(self) -> np.ndarray:
        """Target 0's velocities at steps 0..steps, (steps + 1, 2) [m/s]."""
        return self.targets.vel[0]

    @property
    def series(self) -> np.ndarray:
        """(steps, 3): team AoI [s], error [d_max], informed fraction after each step."""
        return self.acc.series

    @property
    def state(self) -> TeamView:
        """The team now, by robot id (a copy when robots are kept in cell order)."""
        slots = self.team.slot_of
        if not self.plan.sorting:
            slots = slice(None)
        stamps = self.estimates.stamp[:, slots].T
        hops = self.estimates.hops[:, slots].T
        return TeamView(self.team.pos[slots], stamps[:, 0], stamps, hops)

    # ---- stepping ----------------------------------------------------------------------
    def _check(self, status: int, first: int, last: int) -> None:
        if status == STATUS_LOG_FULL:
            raise ContactLogFull(f"contact log of {self.contacts.start.shape[0]} is full")
        if status == STATUS_ESCAPED:
            raise EngineError(
                f"engine status {status}: a robot left the arena in steps {first}-{last}"
            )

    def advance(self, steps: int) -> None:
        """Run the next ``steps`` steps (drawing their noise first)."""
        sc = self.scenario
        n, k = sc.n_robots, self.targets.pos.shape[0]
        first = self.step + 1
        last = min(sc.n_steps, self.step + steps)
        rows = last - first + 1
        plan = self.plan
        turns, observation, replay = self._draws
        if plan.turning and self._turns is not None:  # the whole run's, drawn at the start
            turns = self._turns[first - 1 : last]
        elif plan.turning:
            turns = standard_normal(self.streams.robot_turn, (rows, n))
        if sc.obs_noise > 0.0:
            observation = standard_normal(self.streams.observation, (rows, n, k, 2))
        if plan.sorting:  # draws belong to robot ids; the kernel reads them by slot
            # np.take, not [:, ids]: that gives F-ordered (2-d) or strided (4-d) arrays,
            # and numba compiles its kernel again for each layout (15 s in a fresh install)
            if plan.turning and not plan.turns_by_id:
                turns = np.take(turns, self.team.robot_id, axis=1)
            if sc.obs_noise > 0.0:  # else a placeholder of zeros, never read
                observation = np.take(observation, self.team.robot_id, axis=1)
        if replay.shape[0] > 1:  # logged motion: the block's rows
            replay = replay[first : last + 1]
        status = plan.kernel.function(
            first, last, first,
            *kernel_arguments(
                self.settings, self.team, self.targets, self.estimates,
                Draws(turns, observation, replay), self.work, self.acc, self.contacts,
            ),
        )  # fmt: skip
        self._check(status, first, last)
        self.step = last
        if plan.sorting and self._sort_due(rows):
            self._sort()

    @property
    def kernel(self):
        """The compiled kernel of this run's plan (:mod:`kinetrack.engine.kernels`)."""
        return self.plan.kernel.function

    def _sort_due(self, rows: int) -> bool:
        """Whether to sort now: every :data:`SORT_EVERY` steps, and before a block of
        ``rows`` steps could move a robot further than half the skin since the last sort
        (the pair search would then build its cells afresh)."""
        if self.step - self._sorted_at >= SORT_EVERY:
            return True
        settings = self.settings
        reach = max(g.robot_speed for g in self.scenario.team_groups) * settings.dt * rows
        return self.plan.in_place and 2.0 * (self.work.drift[0] + reach) > settings.skin

    def _sort(self) -> None:
        """Renumber the slots in cell order, so that neighbours sit nearby in memory."""
        status = self._build_cells()
        self._check(status, self.step, self.step)
        self.team, self.estimates = self._reorder(self.team, self.estimates, self.work.cell_robots)
        self._sorted_at = self.step
        self.work.drift[0] = 0.0  # the cells just built are the slots' cells now

    # ---- results -----------------------------------------------------------------------
    def metrics(self) -> dict[str, float]:
        """The run's metrics (docs/model.md section 6) from the window so far."""
        sc, k, failures = self.scenario, self.targets.pos.shape[0], self.plan.failures
        facts = _RUN_FACTS.get(sc, ("summary", k), lambda: _summary_facts(sc, k))
        return summarize(self.acc, *facts, failures=failures)

    def prior_metrics(self) -> dict[str, dict[str, float]]:
        """The run's metrics under each prior measured alongside, by prior: each equal to
        the metrics of the same run under that prior
        (:func:`~kinetrack.metrics.measure_priors`)."""
        sc, k = self.scenario, self.targets.pos.shape[0]
        facts = _RUN_FACTS.get(sc, ("summary", k), lambda: _summary_facts(sc, k))
        return {prior: prior_metrics(self.acc, p, *facts) for p, prior in enumerate(self.priors)}

    def contact_table(self) -> pd.DataFrame:
        """The contact log: robots ``i < j``, ``start`` and ``end`` [s] (``end`` NaN when
        the contact lasts past the run), and the same as steps (``end_step`` -1)."""
        import pandas as pd

        count = int(self.contacts.sizes[0])
        start = self.contacts.start[:count]
        end = self.contacts.end[:count]
        frame = pd.DataFrame(
            {
                "i": self.contacts.robots[:count, 0],
                "j": self.contacts.robots[:count, 1],
                "start": start * self.scenario.dt,
                "end": np.where(end >= 0, end * self.scenario.dt, np.nan),
                "start_step": start,
                "end_step": end,
            }
        )
        return frame.sort_values(["start_step", "i", "j"], ignore_index=True)
