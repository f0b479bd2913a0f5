"""Metrics of one run (docs/model.md section 6): per-step measurement and the run summary.

The engine accumulates sums over the steady-state window into a float64 vector laid out
by the ``ACC_*`` indices below; :func:`summarize` turns it into the run's metrics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kinetrack import theory
from kinetrack.models.estimator import predicted_position

ACC_ERROR = 0  # sum over window robot-steps of error [d_max], uninformed counted
ACC_ERROR_INFORMED = 1  # sum of error over robot-steps holding an estimate
ACC_HOLDING = 2  # robot-steps holding an estimate
ACC_AGE = 3  # sum of age over robot-steps [steps]
ACC_AGE_HOLDING = 4  # sum of age over robot-steps holding an estimate [steps]
ACC_INFORMED = 5  # robot-steps holding information sensed during the run (stamp > 0)
ACC_FRESH = 6  # robot-steps with age <= tau_fresh
ACC_PAIRS = 7  # sum over window steps of the number of pairs within r_c
ACC_ONSETS = 8  # encounter onsets counted at window steps
ACC_STEPS = 9  # window steps measured
ACC_SIZE = 10

METRIC_UNITS: dict[str, str] = {
    "error": "d_max",
    "error_informed": "d_max",
    "aoi": "s",
    "aoi_informed": "s",
    "informed_fraction": "1",
    "fresh_fraction": "1",
    "neighbors": "robots",
    "encounter_rate": "1/s",
    "pair_encounter_rate": "1/s",
    "coverage": "1",
    "staleness": "1",
    "onsets": "onsets",
}
"""Every metric of a run and its unit ("1": dimensionless; d_max: fractions of the arena
diagonal), in record order. The CLI, its JSON output and the report all read this table."""
METRIC_NAMES: tuple[str, ...] = tuple(name for name in METRIC_UNITS if name != "onsets")
"""The summary metrics (``onsets``, a raw count behind the rates, is recorded but not
summarised)."""
SERIES_NAMES: tuple[str, ...] = ("aoi", "error", "informed_fraction")


@njit(cache=True, error_model="numpy")
def measure_step(
    step,
    estimate,
    stamp,
    target_x,
    target_y,
    estimator,
    side,
    d_max,
    uninformed_error,
    dt,
    fresh_steps,
    acc,
    series,
    in_window,
):
    """Measure the team at the end of step ``step`` (time ``step * dt``).

    Adds to ``acc`` when ``in_window``; writes ``series[step - 1]`` (team AoI [s], error
    [d_max], informed fraction) when ``series`` has rows.
    """
    n = stamp.shape[0]
    inv_d_max = 1.0 / d_max
    err_sum = 0.0
    err_holding = 0.0
    holding = 0
    age_sum = 0
    age_holding = 0
    informed = 0
    fresh = 0
    for i in range(n):
        s = stamp[i]
        age = step - (s if s > 0 else 0)
        age_sum += age
        if age <= fresh_steps:
            fresh += 1
        if s >= 0:
            x, y = predicted_position(
                estimate[i, 0],
                estimate[i, 1],
                estimate[i, 2],
                estimate[i, 3],
                age * dt,
                estimator,
                side,
            )
            dx = x - target_x
            dy = y - target_y
            e = math.sqrt(dx * dx + dy * dy) * inv_d_max
            err_sum += e
            err_holding += e
            holding += 1
            age_holding += age
            if s > 0:
                informed += 1
        else:
            err_sum += uninformed_error
    if in_window:
        acc[ACC_ERROR] += err_sum
        acc[ACC_ERROR_INFORMED] += err_holding
        acc[ACC_HOLDING] += holding
        acc[ACC_AGE] += age_sum
        acc[ACC_AGE_HOLDING] += age_holding
        acc[ACC_INFORMED] += informed
        acc[ACC_FRESH] += fresh
        acc[ACC_STEPS] += 1
    if series.shape[0] > 0:
        series[step - 1, 0] = age_sum * dt / n
        series[step - 1, 1] = err_sum / n
        series[step - 1, 2] = informed / n


def fresh_steps(tau_fresh: float, dt: float) -> int:
    """Largest age in whole steps that still counts as fresh (``age <= tau_fresh``)."""
    return int(math.floor(tau_fresh / dt + 1e-9))


def summarize(
    acc: np.ndarray,
    n_robots: int,
    dt: float,
    target_speed: float,
    arena_side: float,
    coverage: float,
) -> dict[str, float]:
    """Run metrics from the window sums ``acc`` (docs/model.md section 6 names).

    ``coverage`` is Lambda = N pi r_c^2 / A and ``staleness`` is X = v_t * aoi / d_max.
    Quantities over an empty set (``error_informed`` when nobody ever held an estimate,
    ``pair_encounter_rate`` for a single robot) are NaN.
    """
    steps = acc[ACC_STEPS]
    robot_steps = steps * n_robots
    window_seconds = steps * dt
    holding = acc[ACC_HOLDING]
    aoi = acc[ACC_AGE] * dt / robot_steps
    pairs_possible = n_robots * (n_robots - 1) / 2
    return {
        "error": acc[ACC_ERROR] / robot_steps,
        "error_informed": acc[ACC_ERROR_INFORMED] / holding if holding else math.nan,
        "aoi": aoi,
        "aoi_informed": acc[ACC_AGE_HOLDING] * dt / holding if holding else math.nan,
        "informed_fraction": acc[ACC_INFORMED] / robot_steps,
        "fresh_fraction": acc[ACC_FRESH] / robot_steps,
        "neighbors": 2.0 * acc[ACC_PAIRS] / robot_steps,
        "encounter_rate": 2.0 * acc[ACC_ONSETS] / (n_robots * window_seconds),
        "pair_encounter_rate": (
            acc[ACC_ONSETS] / (pairs_possible * window_seconds) if pairs_possible else math.nan
        ),
        "coverage": coverage,
        "staleness": float(theory.staleness(target_speed, aoi, arena_side)),
        "onsets": acc[ACC_ONSETS],
    }
