"""The team's state: one typed container of arrays, with shapes and units."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinetrack.config import Scenario
from kinetrack.models.motion import lawnmower_cycle_length, lawnmower_positions
from kinetrack.random import RunStreams


@dataclass
class TeamState:
    """State of N robots and their estimates at the end of a step.

    Attributes
    ----------
    pos : (N, 2) float64
        Robot positions [m] in ``[0, L]^2``.
    heading : (N,) float64
        CRW headings [rad] (unused for lawnmower robots).
    lane_axis, lane_forward, lane_count : (N,) int64
        Lawnmower lanes: 0 parallel to x / 1 parallel to y; +1/-1 direction of lane 0;
        number of lanes.
    lane_offset, lane_phase : (N,) float64
        Lawnmower first-lane coordinate [m] and starting arc length on the cycle [m].
    estimate : (N, 4) float64
        Held target position x, y [m] and observed target velocity vx, vy [m/s].
    stamp : (N,) int64
        Step at which the held information was sensed; 0 for a prior, -1 for none.
    """

    pos: np.ndarray
    heading: np.ndarray
    lane_axis: np.ndarray
    lane_forward: np.ndarray
    lane_count: np.ndarray
    lane_offset: np.ndarray
    lane_phase: np.ndarray
    estimate: np.ndarray
    stamp: np.ndarray

    @classmethod
    def initial(
        cls,
        scenario: Scenario,
        streams: RunStreams,
        target_start: np.ndarray,
        target_velocity: np.ndarray,
    ) -> TeamState:
        """Draw the state at t = 0 (docs/model.md sections 1 to 4; draw order in random.py)."""
        n = scenario.n_robots
        side = scenario.arena_side
        spacing = 2.0 * scenario.sense_radius
        heading = np.zeros(n)
        axis = np.zeros(n, dtype=np.int64)
        forward = np.ones(n, dtype=np.int64)
        count = np.ones(n, dtype=np.int64)
        offset = np.zeros(n)
        phase = np.zeros(n)
        if scenario.robot_motion == "crw":
            pos = streams.robot_init.uniform(0.0, side, (n, 2))
            heading = streams.robot_init.uniform(0.0, 2.0 * math.pi, n)
        else:
            axis = streams.robot_init.integers(0, 2, n).astype(np.int64)
            offset = streams.robot_init.uniform(0.0, min(spacing, side), n)
            forward = np.where(streams.robot_init.integers(0, 2, n) == 1, 1, -1).astype(np.int64)
            fraction = streams.robot_init.random(n)
            count = (np.floor((side - offset) / spacing) + 1).astype(np.int64)
            phase = fraction * lawnmower_cycle_length(count, side, spacing)
            pos = np.empty((n, 2))
            lawnmower_positions(
                pos, 0.0, axis, offset, forward, count, phase, scenario.robot_speed, side, spacing
            )
        estimate = np.zeros((n, 4))
        stamp = np.full(n, -1, dtype=np.int64)
        if scenario.prior == "briefed":
            estimate[:, 0:2] = target_start
            estimate[:, 2:4] = target_velocity
            stamp[:] = 0
        elif scenario.prior == "uniform":
            estimate[:, 0:2] = streams.prior.uniform(0.0, side, (n, 2))
            stamp[:] = 0
        return cls(pos, heading, axis, forward, count, offset, phase, estimate, stamp)
