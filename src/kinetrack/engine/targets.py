"""The targets' paths of one run (docs/model.md section 2), drawn whole before the run
steps: K paths one after another from the target stream (random.py, stream 2)."""

from __future__ import annotations

import math

import numpy as np

from kinetrack.codes import TargetMotionCode, code
from kinetrack.config import Scenario
from kinetrack.engine.noise import standard_normal
from kinetrack.engine.state import Targets
from kinetrack.models.motion import target_path
from kinetrack.random import RunStreams


def target_trajectories(scenario: Scenario, streams: RunStreams) -> Targets:
    """The K targets' paths, drawn one after another from the target stream."""
    rng = streams.target
    side = scenario.arena_side
    paths = []
    grid = scenario.occupancy
    occupied = np.zeros((0, 0), dtype=np.bool_) if grid is None else grid.occupied
    resolution = 1.0 if grid is None else grid.resolution
    for _ in range(scenario.n_targets):
        start = rng.uniform(0.0, side, 2) if grid is None else grid.sample_free(rng, 1)[0]
        heading = rng.uniform(0.0, 2.0 * math.pi)
        turns = standard_normal(rng, (scenario.n_steps,))
        if scenario.target_motion == "waypoint":
            count = scenario.n_steps + 1
            waypoints = (
                rng.uniform(0.0, side, (count, 2)) if grid is None else grid.sample_free(rng, count)
            )
        else:
            waypoints = np.zeros((0, 2))
        paths.append(
            target_path(
                code(TargetMotionCode, scenario.target_motion),
                start,
                heading,
                turns,
                waypoints,
                scenario.target_speed,
                scenario.turn_noise,
                scenario.dt,
                side,
                occupied,
                resolution,
            )  # fmt: skip
        )
    if len(paths) == 1:
        return Targets(paths[0][0][None], paths[0][1][None])
    return Targets(np.stack([p for p, _ in paths]), np.stack([v for _, v in paths]))
