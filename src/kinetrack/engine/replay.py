"""Replay of logged motion in which robots come and go (docs/model.md section 12).

A robot takes part only while it is logged: a *present* robot senses, exchanges and is
measured; an *absent* one keeps what it holds (its estimate ages) but gives, takes and
counts nothing. The compiled kernel is not changed for this: each stretch of steps in
which the same robots are present (a *segment*) runs the ordinary kernel on a compact
team of those robots, and their estimates are put back when it ends. Team metrics are
means over the robots present at each step, averaged over the window's steps at which
anyone is present.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinetrack import theory
from kinetrack.config import Scenario
from kinetrack.engine.kernels import kernel_arguments
from kinetrack.engine.noise import standard_normal
from kinetrack.engine.plan import plan_run
from kinetrack.engine.run import Replay, Run
from kinetrack.engine.state import Draws, Estimates, workspace
from kinetrack.metrics import (
    ACC_AGE,
    ACC_AGE_HOLDING,
    ACC_ERROR,
    ACC_ERROR_INFORMED,
    ACC_FRESH,
    ACC_HOLDING,
    ACC_HOPS,
    ACC_INFORMED,
    ACC_ONSETS,
    ACC_PAIRS,
    ACC_RELAYED,
    ACC_SIZE,
    ACC_STEPS,
    BY_AGE,
    BY_ERROR,
    Accumulators,
)

BLOCK_VALUES = 2**18
"""Robot-steps of positions (and noise draws) held at once: memory is bounded by this and
by the grid, not by robots x steps."""


@dataclass(frozen=True)
class PresenceReplay:
    """Logged motion of robots that come and go, on the grid of steps ``0..steps``.

    Attributes
    ----------
    target_pos, target_vel : (steps + 1, 2) the target's positions [m] and velocities [m/s]
    n_robots : N, robots numbered ``0..N-1``
    robot : (P,) int64, the robot of each present interval
    first, last : (P,) int64, its first and last step (inclusive), sorted by ``first``
    offsets : (P + 1,) int64, interval ``p``'s positions are ``positions[offsets[p]:
        offsets[p + 1]]``, one row per step from ``first[p]`` to ``last[p]``
    positions : (sum of interval lengths, 2) [m], inside ``[0, L]^2``

    Examples
    --------
    Robot 0 is logged for steps 0-10, robot 1 only for steps 4-10:

    >>> import numpy as np
    >>> from kinetrack.engine.replay import PresenceReplay
    >>> replay = PresenceReplay.from_intervals(
    ...     np.zeros((11, 2)), np.zeros((11, 2)), 2,
    ...     [(0, 0, 10, np.full((11, 2), 5.0)), (1, 4, 10, np.full((7, 2), 8.0))])
    >>> replay.present_counts().tolist()
    [1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2]
    """

    target_pos: np.ndarray
    target_vel: np.ndarray
    n_robots: int
    robot: np.ndarray
    first: np.ndarray
    last: np.ndarray
    offsets: np.ndarray
    positions: np.ndarray

    @classmethod
    def from_intervals(cls, target_pos, target_vel, n_robots, intervals) -> PresenceReplay:
        """Build from ``(robot, first, last, positions (last - first + 1, 2))`` tuples."""
        intervals = sorted(intervals, key=lambda item: (item[1], item[0]))
        lengths = [last - first + 1 for _, first, last, _ in intervals]
        offsets = np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)]).astype(np.int64)
        ints = lambda column: np.array(  # noqa: E731
            [item[column] for item in intervals], dtype=np.int64
        )
        positions = (
            np.concatenate([np.asarray(item[3], float) for item in intervals])
            if intervals
            else np.zeros((0, 2))
        )
        return cls(
            target_pos, target_vel, int(n_robots), ints(0), ints(1), ints(2), offsets, positions
        )

    @property
    def steps(self) -> int:
        return self.target_pos.shape[0] - 1

    def present_counts(self) -> np.ndarray:
        """(steps + 1,) int64, the number of robots present at each step."""
        change = np.zeros(self.steps + 2, dtype=np.int64)
        np.add.at(change, self.first, 1)
        np.add.at(change, self.last + 1, -1)
        return np.cumsum(change)[:-1]

    def block_positions(self, first: int, last: int) -> np.ndarray:
        """(last - first + 1, N, 2) positions of steps ``first..last`` by robot id, NaN
        where a robot is absent."""
        out = np.full((last - first + 1, self.n_robots, 2), np.nan)
        for p in np.flatnonzero((self.first <= last) & (self.last >= first)):
            low, high = max(first, self.first[p]), min(last, self.last[p])
            start = self.offsets[p] + (low - self.first[p])
            out[low - first : high - first + 1, self.robot[p]] = self.positions[
                start : start + high - low + 1
            ]
        return out


@dataclass
class _Sums:
    """Window sums of a replay with presence: per-step means summed over steps (``mean_*``)
    and pooled counts over present robot-target-steps."""

    steps: int = 0
    error: float = 0.0
    age: float = 0.0
    informed: float = 0.0
    fresh: float = 0.0
    neighbors: float = 0.0
    onset_share: float = 0.0
    pair_steps: float = 0.0
    pooled: np.ndarray | None = None
    by_target: np.ndarray | None = None

    def add(self, total: np.ndarray, by_target: np.ndarray, present: int, targets: int) -> None:
        """Fold in one segment's accumulators (``present`` robots throughout)."""
        steps = int(total[ACC_STEPS])
        if steps == 0:
            return
        entries = present * targets
        self.steps += steps
        self.error += total[ACC_ERROR] / entries
        self.age += total[ACC_AGE] / entries
        self.informed += total[ACC_INFORMED] / entries
        self.fresh += total[ACC_FRESH] / entries
        self.neighbors += 2.0 * total[ACC_PAIRS] / present
        self.onset_share += 2.0 * total[ACC_ONSETS] / present
        self.pair_steps += steps * present * (present - 1) / 2.0
        self.pooled = total.copy() if self.pooled is None else self.pooled + total
        if by_target.shape[0]:
            share = by_target / present
            self.by_target = share if self.by_target is None else self.by_target + share


@dataclass(frozen=True)
class TeamFrames:
    """The team every few steps of a replay: ``step`` (F,); ``pos`` (F, N, 2) [m] and
    ``stamp`` (F, N) the sensing step of each robot's estimate (-1: none), both NaN / -2
    where a robot is absent."""

    step: np.ndarray
    pos: np.ndarray
    stamp: np.ndarray


def replay_present(
    scenario: Scenario,
    replay: PresenceReplay,
    seed: int,
    series: bool = False,
    frames_every: int = 0,
) -> tuple[dict[str, float], np.ndarray | None, TeamFrames | None]:
    """Sensing, exchange and metrics over logged motion with robots that come and go.

    Returns the metrics (docs/model.md section 6 names, taken over present robots, plus
    ``present_fraction``); with ``series``, a (steps, 4) array of the team-mean AoI [s],
    error [d_max], informed share and present share after each step (the first three
    NaN at a step with nobody present); with ``frames_every`` > 0, the team at every
    ``frames_every``-th step (:class:`TeamFrames`), for an animation.
    """
    n, steps = replay.n_robots, replay.steps
    counts = replay.present_counts()
    at_zero = replay.block_positions(0, 0)[0]
    start_replay = Replay(np.nan_to_num(at_zero)[None], replay.target_pos, replay.target_vel)
    run = Run(scenario, seed, 0, 0, False, replay=start_replay)
    settings, base_team, k = run.settings, run.team, run.targets.pos.shape[0]
    estimates = run.estimates
    trace = np.full((steps if series else 0, 3), np.nan)
    sums = _Sums()
    last_pos = at_zero.copy()  # NaN: absent at the previous step
    far = 4.0 * (scenario.arena_side + scenario.max_comm_radius)
    block = max(1, BLOCK_VALUES // max(1, n * k))
    changes = np.union1d(replay.first, replay.last + 1)
    shots: list[tuple[int, np.ndarray, np.ndarray]] = []
    if frames_every > 0:  # a segment ends at every frame's step
        changes = np.union1d(changes, np.arange(frames_every, steps + 1, frames_every) + 1)
    for block_first in range(1, steps + 1, block):
        block_last = min(steps, block_first + block - 1)
        positions = replay.block_positions(block_first, block_last)
        noise = None
        if scenario.obs_noise > 0.0:  # by robot id, whoever is present
            rows = block_last - block_first + 1
            noise = standard_normal(run.streams.observation, (rows, n, k, 2))
        inside = changes[(changes > block_first) & (changes <= block_last)]
        for first, last in zip(
            [block_first, *inside.tolist()], [*(inside - 1).tolist(), block_last], strict=True
        ):
            ids = np.flatnonzero(~np.isnan(positions[first - block_first, :, 0]))
            if ids.size == 0:  # nobody senses, gives, takes or is measured
                last_pos[:] = np.nan
                if frames_every > 0 and last % frames_every == 0:
                    shots.append((last, last_pos.copy(), np.full(n, -2)))
                continue
            rows = slice(first - block_first, last - block_first + 1)
            start = last_pos[ids].copy()
            arriving = np.flatnonzero(np.isnan(start[:, 0]))  # out of everyone's range before
            start[arriving] = np.column_stack([-far * (arriving + 1.0), np.zeros(arriving.size)])
            team = base_team._make([array[ids] for array in base_team])._replace(
                pos=start, prev_pos=start.copy(), slot_of=np.arange(ids.size)
            )
            held = Estimates(*(np.ascontiguousarray(a[:, ids]) for a in estimates))
            plan = plan_run(scenario, k, replay=True, n_robots=ids.size)
            acc = Accumulators(
                total=np.zeros(ACC_SIZE),
                by_target=np.zeros((k if k > 1 else 0, 3)),
                by_group=np.zeros((0, 4)),
                hop_counts=np.zeros(0),
                series=trace,
                positions=np.zeros((0, 0, 2)),
            )
            observation = (
                np.zeros((1, ids.size, k, 2))
                if noise is None
                else np.ascontiguousarray(noise[rows][:, ids])
            )
            arguments = kernel_arguments(
                settings=settings._replace(
                    cells_per_side=plan.cells_per_side,
                    cell_size=plan.cell_size,
                    by_freshness=plan.by_freshness,
                    every_pair=plan.every_pair,
                ),
                team=team,
                targets=run.targets,
                estimates=held,
                draws=Draws(
                    np.zeros((1, ids.size)), observation, np.ascontiguousarray(positions[rows])
                ),
                work=workspace(scenario, k, plan.cells_per_side, None, False, n_robots=ids.size),
                acc=acc,
                contacts=run.contacts,
            )
            status = plan.kernel.function(first, last, first, *arguments)
            run._check(status, first, last)
            for array, part in zip(estimates, held, strict=True):
                array[:, ids] = part
            last_pos[:] = np.nan
            last_pos[ids] = team.pos
            sums.add(acc.total, acc.by_target, ids.size, k)
            if frames_every > 0 and last % frames_every == 0:
                stamp = np.full(n, -2)
                stamp[ids] = held.stamp[0]
                shots.append((last, last_pos.copy(), stamp))
    window = counts[settings.window_first : steps + 1]
    metrics = _presence_metrics(scenario, sums, window, n, k)
    frames = None
    if frames_every > 0:
        frames = TeamFrames(
            np.array([shot[0] for shot in shots], dtype=np.int64),
            np.array([shot[1] for shot in shots]).reshape(len(shots), n, 2),
            np.array([shot[2] for shot in shots]).reshape(len(shots), n),
        )
    if not series:
        return metrics, None, frames
    return metrics, np.column_stack([trace, counts[1:] / n]), frames


def _presence_metrics(
    scenario: Scenario, sums: _Sums, window_counts: np.ndarray, n: int, k: int
) -> dict[str, float]:
    """Run metrics of a replay with presence (docs/model.md section 12)."""
    dt = scenario.dt
    steps = sums.steps
    nan = math.nan
    pooled = sums.pooled if sums.pooled is not None else np.zeros(ACC_SIZE)
    holding, informed = pooled[ACC_HOLDING], pooled[ACC_INFORMED]
    present_fraction = float(window_counts.mean() / n)
    aoi = sums.age * dt / steps if steps else nan
    d_max = scenario.d_max if scenario.occupancy is not None else None
    metrics = {
        "error": sums.error / steps if steps else nan,
        "error_informed": pooled[ACC_ERROR_INFORMED] / holding if holding else nan,
        "aoi": aoi,
        "aoi_informed": pooled[ACC_AGE_HOLDING] * dt / holding if holding else nan,
        "informed_fraction": sums.informed / steps if steps else nan,
        "fresh_fraction": sums.fresh / steps if steps else nan,
        "neighbors": sums.neighbors / steps if steps else nan,
        "encounter_rate": sums.onset_share / (steps * dt) if steps else nan,
        "pair_encounter_rate": (
            pooled[ACC_ONSETS] / (sums.pair_steps * dt) if sums.pair_steps else nan
        ),
        "coverage": present_fraction * scenario.coverage,  # Lambda of the mean team present
        "staleness": float(
            theory.staleness(scenario.target_speed, aoi, scenario.arena_side, d_max)
        ),
        "hops_mean": pooled[ACC_HOPS] / informed if informed else nan,
        "relayed_fraction": pooled[ACC_RELAYED] / informed if informed else nan,
        "onsets": pooled[ACC_ONSETS],
        "present_fraction": present_fraction,
    }
    if sums.by_target is not None:
        for t in range(k):
            metrics[f"error_target_{t}"] = sums.by_target[t, BY_ERROR] / steps
            metrics[f"aoi_target_{t}"] = sums.by_target[t, BY_AGE] * dt / steps
    return metrics
