"""Public entry points of the engine: validate, draw, dispatch to the kernel, summarize."""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from kinetrack.config import ConfigError, Scenario, make_scenario
from kinetrack.engine.kernels import STATUS_OK, run_steps
from kinetrack.engine.state import TeamState
from kinetrack.metrics import ACC_SIZE, SERIES_NAMES, fresh_steps, summarize
from kinetrack.models.estimator import ESTIMATOR_CODES
from kinetrack.models.exchange import PROTOCOL_CODES
from kinetrack.models.motion import TARGET_MOTIONS, target_path
from kinetrack.random import RunStreams, seed_key

DRAWS_PER_BLOCK = 1 << 19  # noise values drawn at a time: bounds memory for any N
DEFAULT_SEED = 2026


class EngineError(RuntimeError):
    """The kernel reported a state it cannot continue from (a status flag)."""


@dataclass(frozen=True)
class RunResult:
    """One run's metrics and, when asked for, its per-step series.

    ``metrics`` maps MODEL.md section 4 names to values; ``series`` is (steps, 3): team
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
    return target_path(TARGET_MOTIONS.index(scenario.target_motion), start, heading, turns,
                       waypoints, scenario.target_speed, scenario.turn_noise, scenario.dt, side)


def simulate_run(scenario: Scenario, seed: int = DEFAULT_SEED, condition: int = 0,
                 replicate: int = 0, series: bool = False) -> RunResult:
    """Simulate one run ``(condition, replicate)`` of a study with seed ``seed``.

    Parameters
    ----------
    scenario : a validated :class:`~kinetrack.config.Scenario`
    seed, condition, replicate : the run's seed key (MODEL.md section 5)
    series : also return the per-step team AoI, error and informed fraction
    """
    streams = RunStreams.for_run(seed, condition, replicate)
    target_pos, target_vel = target_trajectory(scenario, streams)
    state = TeamState.initial(scenario, streams, target_pos[0], target_vel[0])
    n = scenario.n_robots
    steps = scenario.n_steps
    per_side, cell_size = grid_shape(scenario)
    ints = lambda: np.empty(n, dtype=np.int64)  # noqa: E731
    cell_start = np.zeros(per_side * per_side + 1, dtype=np.int64)
    acc = np.zeros(ACC_SIZE)
    series_out = np.zeros((steps if series else 0, len(SERIES_NAMES)))
    crw = scenario.robot_motion == "crw"
    noisy = scenario.obs_noise > 0.0
    block = max(1, min(steps, DRAWS_PER_BLOCK // n))
    no_turns = np.zeros((1, n))
    no_obs = np.zeros((1, n, 2))
    prev_pos = np.empty_like(state.pos)
    window_first = steps - scenario.window_steps + 1
    for first in range(1, steps + 1, block):
        last = min(steps, first + block - 1)
        rows = last - first + 1
        turns = streams.robot_turn.standard_normal((rows, n)) if crw else no_turns
        obs = streams.observation.standard_normal((rows, n, 2)) if noisy else no_obs
        status = run_steps(
            first, last, first,
            state.pos, prev_pos, state.heading, state.lane_axis, state.lane_offset,
            state.lane_forward, state.lane_count, state.lane_phase,
            0 if crw else 1, scenario.robot_speed, scenario.turn_noise, turns, obs,
            scenario.obs_noise, target_pos, target_vel, scenario.sense_radius,
            scenario.comm_radius, PROTOCOL_CODES[scenario.protocol],
            state.estimate, state.stamp, ESTIMATOR_CODES[scenario.estimator],
            scenario.arena_side, scenario.d_max, scenario.uninformed_error, scenario.dt,
            fresh_steps(scenario.fresh_threshold, scenario.dt), window_first,
            cell_size, per_side, cell_start, ints(),
            ints(), ints(), ints(), np.empty((n, 4)), ints(), ints(), ints(), ints(),
            acc, series_out,
        )
        if status != STATUS_OK:
            raise EngineError(f"engine status {status}: a robot left the arena at steps {first}-{last}")
    metrics = summarize(acc, n, scenario.dt, scenario.target_speed, scenario.d_max,
                        scenario.coverage)
    return RunResult(metrics, series_out if series else None)


def scenario_record(scenario: Scenario) -> dict[str, Any]:
    """The scenario's parameters as record columns (``tau_fresh`` as actually used)."""
    record = scenario.model_dump()
    record["tau_fresh"] = scenario.fresh_threshold
    return record


def simulate(scenario: Scenario | dict | None = None, replicates: int = 10,
             seed: int = DEFAULT_SEED, *, condition: int = 0, workers: int | None = None,
             series: bool = False) -> pd.DataFrame | tuple[pd.DataFrame, pd.DataFrame]:
    """Run ``replicates`` independent runs of one scenario.

    Parameters
    ----------
    scenario : Scenario, a dict of fields, or None for the paper's base condition
    replicates : number of runs; replicate r uses seed key ``(seed, condition, r)``
    seed : study seed (MODEL.md section 5)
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
    if int(replicates) < 1:
        raise ConfigError(f"replicates must be >= 1 (got {replicates})")
    workers = max(1, min(int(workers or os.cpu_count() or 1), replicates))

    def one(replicate: int) -> RunResult:
        return simulate_run(scenario, seed, condition, replicate, series)

    if workers == 1:
        results = [one(r) for r in range(replicates)]
    else:
        results = [one(0)]  # compiles (or loads the cache) once, not in every thread
        with ThreadPoolExecutor(max_workers=workers) as pool:
            results += list(pool.map(one, range(1, replicates)))
    params = scenario_record(scenario)
    rows = [
        {"condition": condition, "replicate": r, "seed": seed,
         "seed_key": seed_key(seed, condition, r), **params, **res.metrics}
        for r, res in enumerate(results)
    ]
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
