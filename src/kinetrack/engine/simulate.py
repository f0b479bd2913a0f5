"""Public entry points of the engine: validate, draw, dispatch to the kernel, summarize."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

import numpy as np

from kinetrack.config import (
    ROBOT_MOTIONS,
    TARGET_MOTIONS,
    Scenario,
    check_seed,
    make_scenario,
    require_count,
)
from kinetrack.engine.kernels import STATUS_OK, run_steps
from kinetrack.engine.state import TeamState
from kinetrack.memory import NOISE_DRAWS_PER_BLOCK, check_simulation, require_memory, run_bytes
from kinetrack.metrics import ACC_SIZE, SERIES_NAMES, fresh_steps, summarize
from kinetrack.models.estimator import ESTIMATOR_CODES
from kinetrack.models.exchange import PROTOCOL_CODES
from kinetrack.models.motion import ROBOT_CRW, ROBOT_REPLAY, target_path
from kinetrack.random import RunStreams, seed_key

DRAWS_PER_BLOCK = NOISE_DRAWS_PER_BLOCK  # one source: the memory estimate counts the same blocks
DEFAULT_SEED = 2026


class EngineError(RuntimeError):
    """The kernel reported a state it cannot continue from (a status flag)."""


@dataclass(frozen=True)
class RunResult:
    """One run's metrics and, when asked for, its per-step series.

    ``metrics`` maps docs/model.md section 6 names to values; ``series`` is (steps, 3): team
    AoI [s], team error [d_max] and informed fraction after each step, or ``None``.
    """

    metrics: dict[str, float]
    series: np.ndarray | None


def grid_shape(scenario: Scenario) -> tuple[int, float]:
    """Cells per side and cell side [m] of the neighbour grid: cells no smaller than r_c,
    and no more than about ``4 N`` of them (a sparse team needs few cells)."""
    by_radius = int(math.floor(scenario.arena_side / scenario.comm_radius))
    by_count = int(math.ceil(2.0 * math.sqrt(scenario.n_robots)))
    per_side = max(1, min(by_radius, by_count))
    return per_side, scenario.arena_side / per_side


def target_trajectory(scenario: Scenario, streams: RunStreams) -> tuple[np.ndarray, np.ndarray]:
    """The target's path: positions and velocities at steps 0..steps, each (steps + 1, 2)."""
    rng = streams.target
    side = scenario.arena_side
    start = rng.uniform(0.0, side, 2)
    heading = rng.uniform(0.0, 2.0 * math.pi)
    turns = rng.standard_normal(scenario.n_steps)
    if scenario.target_motion == "waypoint":
        waypoints = rng.uniform(0.0, side, (scenario.n_steps + 1, 2))
    else:
        waypoints = np.zeros((0, 2))
    return target_path(
        TARGET_MOTIONS.index(scenario.target_motion),
        start,
        heading,
        turns,
        waypoints,
        scenario.target_speed,
        scenario.turn_noise,
        scenario.dt,
        side,
    )


@dataclass(frozen=True)
class Replay:
    """Logged trajectories to replay instead of simulated motion (``kinetrack tracks``).

    ``robot_pos`` (steps + 1, N, 2) and ``target_pos``/``target_vel`` (steps + 1, 2), in
    metres and m/s, sampled every ``dt`` from t = 0, inside ``[0, L]^2``.
    """

    robot_pos: np.ndarray
    target_pos: np.ndarray
    target_vel: np.ndarray


def replay_run(
    scenario: Scenario, replay: Replay, seed: int = DEFAULT_SEED, series: bool = False
) -> RunResult:
    """Sensing, exchange and metrics (docs/model.md sections 3 to 6) over logged motion."""
    run = Run(scenario, seed, 0, 0, series, replay=replay)
    run.advance(scenario.n_steps)
    return RunResult(run.metrics(), run.series if series else None)


class Run:
    """One run's arrays and draws, advanced by the compiled kernel block by block.

    Used by :func:`simulate_run` (whole run) and :func:`iterate_run` (step by step); both
    consume the draw plan of :mod:`kinetrack.random` identically, so they agree exactly.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        condition: int,
        replicate: int,
        series: bool,
        replay: Replay | None = None,
    ) -> None:
        self.scenario = scenario
        self.streams = RunStreams.for_run(seed, condition, replicate)
        if replay is None:
            self.target_pos, self.target_vel = target_trajectory(scenario, self.streams)
        else:
            self.target_pos, self.target_vel = replay.target_pos, replay.target_vel
        self.state = TeamState.initial(
            scenario, self.streams, self.target_pos[0], self.target_vel[0]
        )
        n = scenario.n_robots
        self._motion = ROBOT_MOTIONS.index(scenario.robot_motion)
        self._replay_pos = np.zeros((1, 1, 2))
        if replay is not None:
            self._motion = ROBOT_REPLAY
            self._replay_pos = replay.robot_pos
            self.state.pos[:] = replay.robot_pos[0]
        self.per_side, self.cell_size = grid_shape(scenario)
        self.acc = np.zeros(ACC_SIZE)
        self.series = np.zeros((scenario.n_steps if series else 0, len(SERIES_NAMES)))
        self.prev_pos = self.state.pos.copy()
        self.step = 0
        self._crw = self._motion == ROBOT_CRW
        self._no_turns = np.zeros((1, n))
        self._no_obs = np.zeros((1, n, 2))
        ints = lambda: np.empty(n, dtype=np.int64)  # noqa: E731
        self._work = (
            np.zeros(self.per_side * self.per_side + 1, dtype=np.int64),
            ints(),
            np.empty((n, 2)),
            ints(),
            ints(),
            ints(),
            ints(),
            np.empty((n, 4)),
            ints(),
            ints(),
            ints(),
            ints(),
        )

    def advance(self, steps: int) -> None:
        """Run the next ``steps`` steps (drawing their noise first)."""
        sc = self.scenario
        st = self.state
        n = sc.n_robots
        first = self.step + 1
        last = min(sc.n_steps, self.step + steps)
        rows = last - first + 1
        turns = self.streams.robot_turn.standard_normal((rows, n)) if self._crw else self._no_turns
        if sc.obs_noise > 0.0:
            obs = self.streams.observation.standard_normal((rows, n, 2))
        else:
            obs = self._no_obs
        status = run_steps(
            first,
            last,
            first,
            st.pos,
            self.prev_pos,
            st.heading,
            st.lane_axis,
            st.lane_offset,
            st.lane_forward,
            st.lane_count,
            st.lane_phase,
            self._motion,
            sc.robot_speed,
            sc.turn_noise,
            turns,
            self._replay_pos,
            obs,
            sc.obs_noise,
            self.target_pos,
            self.target_vel,
            sc.sense_radius,
            sc.comm_radius,
            PROTOCOL_CODES[sc.protocol],
            st.estimate,
            st.stamp,
            ESTIMATOR_CODES[sc.estimator],
            sc.arena_side,
            sc.d_max,
            sc.uninformed_error,
            sc.dt,
            # Ages never exceed n_steps, so a longer threshold is the same (and fits int64).
            min(fresh_steps(sc.fresh_threshold, sc.dt), sc.n_steps + 1),
            sc.n_steps - sc.window_steps + 1,
            self.cell_size,
            self.per_side,
            *self._work,
            self.acc,
            self.series,
        )
        if status != STATUS_OK:
            raise EngineError(
                f"engine status {status}: a robot left the arena in steps {first}-{last}"
            )
        self.step = last

    def metrics(self) -> dict[str, float]:
        """The run's metrics (docs/model.md section 6) from the window so far."""
        sc = self.scenario
        return summarize(self.acc, sc.n_robots, sc.dt, sc.target_speed, sc.arena_side, sc.coverage)


def simulate_run(
    scenario: Scenario,
    seed: int = DEFAULT_SEED,
    condition: int = 0,
    replicate: int = 0,
    series: bool = False,
) -> RunResult:
    """Simulate one run ``(condition, replicate)`` of a study with seed ``seed``.

    Parameters
    ----------
    scenario : a validated :class:`~kinetrack.config.Scenario`
    seed, condition, replicate : the run's seed key (docs/model.md section 8)
    series : also return the per-step team AoI, error and informed fraction
    """

    check_seed(seed)
    require_count("condition", condition, 0)
    require_count("replicate", replicate, 0)
    require_memory("one run", run_bytes(scenario, series), "use fewer robots or steps")
    run = Run(scenario, seed, condition, replicate, series)
    block = max(1, DRAWS_PER_BLOCK // scenario.n_robots)
    while run.step < scenario.n_steps:
        run.advance(block)
    return RunResult(run.metrics(), run.series if series else None)


def iterate_run(
    scenario: Scenario,
    seed: int = DEFAULT_SEED,
    condition: int = 0,
    replicate: int = 0,
    series: bool = False,
) -> Iterator[Run]:
    """Yield the :class:`Run` after each step (state at ``run.step``; with ``series``,
    ``run.series[step - 1]`` is the engine's team AoI, error and informed fraction); for
    inspection, animation and tests. Same draws and results as :func:`simulate_run`."""
    run = Run(scenario, seed, condition, replicate, series=series)
    while run.step < scenario.n_steps:
        run.advance(1)
        yield run


def scenario_record(scenario: Scenario) -> dict[str, Any]:
    """The scenario's parameters as record columns (``tau_fresh`` as actually used)."""
    record = scenario.model_dump()
    record["tau_fresh"] = scenario.fresh_threshold
    return record


def run_record(
    scenario: Scenario,
    seed: int,
    condition: int,
    replicate: int,
    metrics: dict[str, float],
    **labels: Any,
) -> dict[str, Any]:
    """One run as a table row, the same for :func:`simulate` and study workers: ``labels``
    (``run_id``, ``study``, ``group`` ...), then ``condition``, ``replicate``, ``seed``,
    ``seed_key``, every parameter, every metric."""
    return {
        **labels,
        "condition": condition,
        "replicate": replicate,
        "seed": seed,
        "seed_key": seed_key(seed, condition, replicate),
        **scenario_record(scenario),
        **metrics,
    }


def simulate(
    scenario: Scenario | dict | None = None,
    replicates: int = 10,
    seed: int = DEFAULT_SEED,
    *,
    condition: int = 0,
    workers: int | None = None,
    series: bool = False,
) -> pd.DataFrame | tuple[pd.DataFrame, pd.DataFrame]:
    """Run ``replicates`` independent runs of one scenario.

    Parameters
    ----------
    scenario : Scenario, a dict of fields, or None for the paper's base condition
    replicates : number of runs; replicate r uses seed key ``(seed, condition, r)``
    seed : study seed (docs/model.md section 8)
    workers : threads running replicates at once (default: all cores); results do not
        depend on it
    series : also return a long table of per-step series (replicate, step, t, ...)

    Returns
    -------
    records : DataFrame, one row per replicate: parameters, ``seed_key``, metrics,
        ``coverage`` (Lambda) and ``staleness`` (X)
    series : DataFrame, only when ``series`` is true
    """

    if not isinstance(scenario, Scenario):
        scenario = make_scenario(scenario or {})
    require_count("replicates", replicates)
    require_count("workers", workers)
    check_seed(seed)
    require_count("condition", condition, 0)
    workers = max(1, min(int(workers or os.cpu_count() or 1), replicates))
    check_simulation(scenario, replicates, workers, series)

    def one(replicate: int) -> RunResult:
        return simulate_run(scenario, seed, condition, replicate, series)

    if workers == 1:
        results = [one(r) for r in range(replicates)]
    else:
        # The first run compiles (or loads the cache) once, not in every thread.
        results = [] if run_steps.signatures else [one(0)]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            results += list(pool.map(one, range(len(results), replicates)))
    rows = [run_record(scenario, seed, condition, r, res.metrics) for r, res in enumerate(results)]
    import pandas as pd  # here, not at import: study workers never need it

    records = pd.DataFrame(rows)
    if not series:
        return records
    frames = []
    for r, res in enumerate(results):
        frame = pd.DataFrame(res.series, columns=list(SERIES_NAMES))
        frame.insert(0, "t", np.arange(1, scenario.n_steps + 1) * scenario.dt)
        frame.insert(0, "step", np.arange(1, scenario.n_steps + 1))
        frame.insert(0, "replicate", r)
        frames.append(frame)
    return records, pd.concat(frames, ignore_index=True)
