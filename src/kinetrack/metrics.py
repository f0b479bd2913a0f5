"""Metrics of one run (docs/model.md section 6): per-step measurement and the run summary.

The engine accumulates sums over the steady-state window into a float64 vector laid out
by the ``ACC_*`` indices below; :func:`summarize` turns it into the run's metrics.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from kinetrack import theory
from kinetrack.models.estimator import predicted_position

ACC_ERROR = 0  # sum over window robot-target-steps of error [d_max], uninformed counted
ACC_ERROR_INFORMED = 1  # sum of error over robot-target-steps holding an estimate
ACC_HOLDING = 2  # robot-target-steps holding an estimate
ACC_AGE = 3  # sum of age over robot-target-steps [steps]
ACC_AGE_HOLDING = 4  # sum of age over robot-target-steps holding an estimate [steps]
ACC_INFORMED = 5  # robot-target-steps holding information sensed during the run (stamp > 0)
ACC_FRESH = 6  # robot-target-steps with age <= tau_fresh
ACC_PAIRS = 7  # sum over window steps of the number of pairs within r_c
ACC_ONSETS = 8  # encounter onsets counted at window steps
ACC_STEPS = 9  # window steps measured
ACC_HOPS = 10  # sum of hop counts over informed robot-target-steps
ACC_RELAYED = 11  # informed robot-target-steps whose estimate came by >= 1 hop
ACC_SIZE = 12
BY_ERROR, BY_AGE, BY_INFORMED = 0, 1, 2  # columns of the per-target and per-group sums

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
    "hops_mean": "hops",
    "relayed_fraction": "1",
    "onsets": "onsets",
}
"""Every metric of a run and its unit ("1": dimensionless; d_max: fractions of the arena
diagonal), in record order. The CLI, its JSON output and the report all read this table.
Runs with groups or several targets add ``<metric>_<group>`` and ``<metric>_target_<k>``
columns (see :func:`summarize`)."""
METRIC_NAMES: tuple[str, ...] = tuple(name for name in METRIC_UNITS if name != "onsets")
"""The summary metrics (``onsets``, a raw count behind the rates, is recorded but not
summarised)."""
SERIES_NAMES: tuple[str, ...] = ("aoi", "error", "informed_fraction")
GROUP_METRICS: tuple[str, ...] = ("error", "aoi", "informed_fraction")


def metric_unit(name: str) -> str:
    """Unit of a metric column, including ``<metric>_<group>`` and ``<metric>_target_<k>``
    breakdown columns (which take their metric's unit)."""
    if name in METRIC_UNITS:
        return METRIC_UNITS[name]
    for metric in sorted(GROUP_METRICS, key=len, reverse=True):
        if name.startswith(metric + "_"):
            return METRIC_UNITS[metric]
    raise KeyError(name)


def metric_columns(columns) -> list[str]:
    """The summary metrics among ``columns``, then their breakdown columns, in order."""
    given = set(columns)
    names = [c for c in METRIC_NAMES if c in given]
    seen = set(names)  # a set: a run with many targets has thousands of columns
    prefixes = tuple(metric + "_" for metric in GROUP_METRICS)
    for column in columns:
        if column in METRIC_UNITS or column in seen:
            continue
        if column.startswith(prefixes):
            names.append(column)
            seen.add(column)
    return names


class Accumulators(NamedTuple):
    """Window sums of one run, filled by :func:`measure_step` and the pair search.

    Attributes
    ----------
    total : (ACC_SIZE,) float64, team sums laid out by the ``ACC_*`` indices
    by_target : (K, 3) or (0, 3) float64, per-target error [d_max], age [steps] and
        informed sums (only when K > 1)
    by_group : (G, 3) or (0, 3) float64, the same per robot group (only with groups)
    hop_counts : (steps + 1,) or (0,) float64, informed robot-target-steps by hop count
    series : (steps, 3) or (0, 3) float64, team AoI [s], error [d_max], informed fraction
    """

    total: np.ndarray
    by_target: np.ndarray
    by_group: np.ndarray
    hop_counts: np.ndarray
    series: np.ndarray


@njit(cache=True, error_model="numpy", inline="always")
def robot_error(value, t, i, age, target_x, target_y, estimator, side, dt, inv_d_max):
    """Error [d_max] of robot ``i``'s estimate of target ``t`` at ``age`` steps."""
    x, y = predicted_position(
        value[t, i, 0], value[t, i, 1], value[t, i, 2], value[t, i, 3], age * dt, estimator, side
    )
    dx = x - target_x
    dy = y - target_y
    return math.sqrt(dx * dx + dy * dy) * inv_d_max


@njit(cache=True, error_model="numpy")
def measure_step(
    step,
    value,
    stamp,
    hops,
    targets_pos,
    estimator,
    side,
    d_max,
    uninformed_error,
    dt,
    fresh_steps,
    total,
    by_target,
    series,
    in_window,
):
    """Measure the team at the end of step ``step`` (time ``step * dt``).

    ``value``/``stamp``/``hops`` are the (K, N, 4), (K, N), (K, N) estimates and
    ``targets_pos`` (K, steps + 1, 2). Adds the team sums to ``total`` (``ACC_*``) when
    ``in_window``; writes ``series[step - 1]`` (team AoI [s], error [d_max], informed
    fraction, means over robots and targets) when it has rows, and each target's error,
    age and informed sums to ``by_target`` (K, 3) when it has rows. The per-group and
    hop-count sums are :func:`measure_breakdown`'s.
    """
    k, n = stamp.shape
    inv_d_max = 1.0 / d_max
    per_target = by_target.shape[0] > 0 and in_window
    err_sum = 0.0
    err_holding = 0.0
    holding = 0
    age_sum = 0
    age_holding = 0
    informed = 0
    fresh = 0
    hop_sum = 0
    relayed = 0
    for t in range(k):
        target_x = targets_pos[t, step, 0]
        target_y = targets_pos[t, step, 1]
        target_err = 0.0  # this target's sums (for one target: the team's, bit for bit)
        target_age = 0
        target_informed = 0
        for i in range(n):
            s = stamp[t, i]
            age = step - (s if s > 0 else 0)
            target_age += age
            if age <= fresh_steps:
                fresh += 1
            if s >= 0:
                e = robot_error(
                    value, t, i, age, target_x, target_y, estimator, side, dt, inv_d_max
                )
                target_err += e
                err_holding += e
                holding += 1
                age_holding += age
                if s > 0:
                    target_informed += 1
                    h = hops[t, i]
                    hop_sum += h
                    relayed += h > 0
            else:
                target_err += uninformed_error
        err_sum += target_err
        age_sum += target_age
        informed += target_informed
        if per_target:
            by_target[t, BY_ERROR] += target_err
            by_target[t, BY_AGE] += target_age
            by_target[t, BY_INFORMED] += target_informed
    if in_window:
        total[ACC_ERROR] += err_sum
        total[ACC_ERROR_INFORMED] += err_holding
        total[ACC_HOLDING] += holding
        total[ACC_AGE] += age_sum
        total[ACC_AGE_HOLDING] += age_holding
        total[ACC_INFORMED] += informed
        total[ACC_FRESH] += fresh
        total[ACC_STEPS] += 1
        total[ACC_HOPS] += hop_sum
        total[ACC_RELAYED] += relayed
    if series.shape[0] > 0:
        entries = n * k
        series[step - 1, 0] = age_sum * dt / entries
        series[step - 1, 1] = err_sum / entries
        series[step - 1, 2] = informed / entries


@njit(cache=True, error_model="numpy")
def measure_breakdown(
    step,
    value,
    stamp,
    hops,
    targets_pos,
    robot_group,
    estimator,
    side,
    d_max,
    uninformed_error,
    dt,
    by_group,
    hop_counts,
):
    """Window sums by robot group (``by_group`` (G, 3), ``robot_group`` (N,): error
    [d_max], age [steps], informed robot-steps) and by hop count (``hop_counts``), for a
    window step."""
    k, n = stamp.shape
    inv_d_max = 1.0 / d_max
    per_group = by_group.shape[0] > 0
    histogram = hop_counts.shape[0] > 0
    for t in range(k):
        target_x = targets_pos[t, step, 0]
        target_y = targets_pos[t, step, 1]
        for i in range(n):
            s = stamp[t, i]
            age = step - (s if s > 0 else 0)
            e = uninformed_error
            if s >= 0:
                e = robot_error(
                    value, t, i, age, target_x, target_y, estimator, side, dt, inv_d_max
                )
            informed = 1 if s > 0 else 0
            if histogram and s > 0:
                hop_counts[hops[t, i]] += 1
            if per_group:
                g = robot_group[i]
                by_group[g, BY_ERROR] += e
                by_group[g, BY_AGE] += age
                by_group[g, BY_INFORMED] += informed


def fresh_steps(tau_fresh: float, dt: float) -> int:
    """Largest age in whole steps that still counts as fresh (``age <= tau_fresh``).

    A threshold beyond any representable step count (``r_s / v_t`` with a vanishing
    target speed overflows to infinity) is capped at 2**62 steps: every age is fresh.
    """
    steps = tau_fresh / dt + 1e-9
    if not steps < 2.0**62:
        return 2**62
    return int(math.floor(steps))


def summarize(
    acc: Accumulators,
    n_robots: int,
    dt: float,
    target_speed: float,
    arena_side: float,
    coverage: float,
    n_targets: int = 1,
    groups: tuple[tuple[str, int], ...] = (),
    d_max: float | None = None,
) -> dict[str, float]:
    """Run metrics from the window sums ``acc`` (docs/model.md section 6 names).

    ``coverage`` is Lambda = sum_i pi r_c,i^2 / A and ``staleness`` is X = v_t aoi / d_max
    (``d_max`` the arena's diagonal unless given: a map's longest free distance).
    With K targets, ``error``, ``aoi``, ``informed_fraction``, ``fresh_fraction`` and
    ``staleness`` are means over targets, ``error_informed``, ``aoi_informed``, ``hops_mean``
    and ``relayed_fraction`` pool all robot-target pairs, and ``error_target_<k>`` and
    ``aoi_target_<k>`` are added when K > 1. ``groups`` (name, count) adds ``error_<name>``,
    ``aoi_<name>`` and ``informed_fraction_<name>``. Quantities over an empty set are NaN.
    """
    total = acc.total
    steps = total[ACC_STEPS]
    robot_steps = steps * n_robots * n_targets
    window_seconds = steps * dt
    holding = total[ACC_HOLDING]
    informed = total[ACC_INFORMED]
    aoi = total[ACC_AGE] * dt / robot_steps
    pairs_possible = n_robots * (n_robots - 1) / 2
    metrics = {
        "error": total[ACC_ERROR] / robot_steps,
        "error_informed": total[ACC_ERROR_INFORMED] / holding if holding else math.nan,
        "aoi": aoi,
        "aoi_informed": total[ACC_AGE_HOLDING] * dt / holding if holding else math.nan,
        "informed_fraction": informed / robot_steps,
        "fresh_fraction": total[ACC_FRESH] / robot_steps,
        "neighbors": 2.0 * total[ACC_PAIRS] / (steps * n_robots),
        "encounter_rate": 2.0 * total[ACC_ONSETS] / (n_robots * window_seconds),
        "pair_encounter_rate": (
            total[ACC_ONSETS] / (pairs_possible * window_seconds) if pairs_possible else math.nan
        ),
        "coverage": coverage,
        "staleness": float(theory.staleness(target_speed, aoi, arena_side, d_max)),
        "hops_mean": total[ACC_HOPS] / informed if informed else math.nan,
        "relayed_fraction": total[ACC_RELAYED] / informed if informed else math.nan,
        "onsets": total[ACC_ONSETS],
    }
    if acc.by_target.shape[0] > 0:
        for t in range(acc.by_target.shape[0]):
            metrics[f"error_target_{t}"] = acc.by_target[t, BY_ERROR] / (steps * n_robots)
            metrics[f"aoi_target_{t}"] = acc.by_target[t, BY_AGE] * dt / (steps * n_robots)
    for g, (name, count) in enumerate(groups):
        entries = steps * count * n_targets
        metrics[f"error_{name}"] = acc.by_group[g, BY_ERROR] / entries
        metrics[f"aoi_{name}"] = acc.by_group[g, BY_AGE] * dt / entries
        metrics[f"informed_fraction_{name}"] = acc.by_group[g, BY_INFORMED] / entries
    return metrics
