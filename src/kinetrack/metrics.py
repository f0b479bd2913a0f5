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
from kinetrack.metric_names import METRIC_UNITS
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
# Robot failures only (docs/model.md, "Robot failures"): the team's means at each step,
# over its working robots, summed over window steps; a step with none counts as uninformed.
ACC_MEAN_ERROR = 12  # error [d_max] (uninformed_error at a step with no working robot)
ACC_MEAN_AGE = 13  # age [steps] (steps with working robots only)
ACC_MEAN_INFORMED = 14  # informed share (0 at a step with no working robot)
ACC_MEAN_FRESH = 15  # fresh share (0 at a step with no working robot)
ACC_MEAN_NEIGHBORS = 16  # 2 pairs / working robots (steps with working robots only)
ACC_MEAN_ONSETS = 17  # 2 onsets / working robots (steps with working robots only)
ACC_WORKING_STEPS = 18  # window steps with at least one working robot
ACC_WORKING = 19  # window robot-steps of working robots
ACC_WORKING_PAIRS = 20  # sum over window steps of the pairs of working robots
ACC_SIZE = 21
PRIOR_SUMS = (ACC_ERROR, ACC_ERROR_INFORMED, ACC_HOLDING, ACC_AGE_HOLDING)
"""The window sums that differ between priors (docs/model.md section 3, ``prior``): a run
measured under other priors alongside (:func:`measure_priors`) keeps these, in this order,
per prior in ``Accumulators.by_prior``; every other sum is the same under each prior."""
BY_ERROR, BY_AGE, BY_INFORMED, BY_WORKING = 0, 1, 2, 3  # columns of the per-target and
# per-group sums (BY_WORKING: robot-target-steps of working robots, per group only; with
# failures, a target's columns hold its per-step means, as ACC_MEAN_*)


class Accumulators(NamedTuple):
    """Window sums of one run, filled by :func:`measure_step` and the pair search.

    Attributes
    ----------
    total : (ACC_SIZE,) float64, team sums laid out by the ``ACC_*`` indices
    by_target : (K, 3) or (0, 3) float64, per-target error [d_max], age [steps] and
        informed sums (only when K > 1)
    by_group : (G, 4) or (0, 4) float64, the same per robot group (only with groups), and
        the group's working robot-target-steps
    hop_counts : (steps + 1,) or (0,) float64, informed robot-target-steps by hop count
    series : (steps, 3) or (0, 3) float64, team AoI [s], error [d_max], informed fraction
    positions : (steps + 1, N, 2) or (0, 0, 2) float64, every robot's position at each
        step by robot id [m], when recorded (to replay the motion under another protocol)
    prior_values : (P, K, N, 4) or (0, 0, 0, 4) float64, what each robot would hold at
        t = 0 under each of P other priors (x, y [m], vx, vy [m/s]), for a run of
        uninformed robots measured under those priors alongside (:func:`measure_priors`)
    by_prior : (P, 4) or (0, 4) float64, the :data:`PRIOR_SUMS` under each of those priors
    """

    total: np.ndarray
    by_target: np.ndarray
    by_group: np.ndarray
    hop_counts: np.ndarray
    series: np.ndarray
    positions: np.ndarray
    prior_values: np.ndarray = np.zeros((0, 0, 0, 4))
    by_prior: np.ndarray = np.zeros((0, 4))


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
    failing,
    fail_step,
):
    """Measure the team at the end of step ``step`` (time ``step * dt``).

    ``value``/``stamp``/``hops`` are the (K, N, 4), (K, N), (K, N) estimates and
    ``targets_pos`` (K, steps + 1, 2). Adds the team sums to ``total`` (``ACC_*``) when
    ``in_window``; writes ``series[step - 1]`` (team AoI [s], error [d_max], informed
    fraction, means over robots and targets) when it has rows, and each target's error,
    age and informed sums to ``by_target`` (K, 3) when it has rows. The per-group and
    hop-count sums are :func:`measure_breakdown`'s. When ``failing``, robots whose
    ``fail_step`` (N,) is ``step`` or earlier have failed and are not measured: the
    pooled sums are over working robots, the step's team means go to ``ACC_MEAN_*`` (and
    each target's to ``by_target``), and the series holds those means (AoI NaN, error
    ``uninformed_error`` and informed fraction 0 at a step with no working robot).

    Arrays and scalars, not containers: every kernel calls this every step, and a
    container argument costs numba about 200 ns a call (measured; 5% of a step of the
    paper's 40-robot team).
    """
    k, n = stamp.shape
    working = n
    if failing:
        working = 0
        for i in range(n):
            working += fail_step[i] > step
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
            if failing and fail_step[i] <= step:
                continue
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
        if per_target and failing:  # this step's means over the working robots
            if working > 0:
                by_target[t, BY_ERROR] += target_err / working
                by_target[t, BY_AGE] += target_age / working
                by_target[t, BY_INFORMED] += target_informed / working
            else:
                by_target[t, BY_ERROR] += uninformed_error
        elif per_target:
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
    if failing and in_window:
        total[ACC_WORKING] += working
        total[ACC_WORKING_PAIRS] += working * (working - 1) // 2
        if working > 0:
            entries = working * k
            total[ACC_MEAN_ERROR] += err_sum / entries
            total[ACC_MEAN_AGE] += age_sum / entries
            total[ACC_MEAN_INFORMED] += informed / entries
            total[ACC_MEAN_FRESH] += fresh / entries
            total[ACC_WORKING_STEPS] += 1
        else:
            total[ACC_MEAN_ERROR] += uninformed_error
    if failing and series.shape[0] > 0 and working == 0:
        series[step - 1, 0] = math.nan
        series[step - 1, 1] = uninformed_error
        series[step - 1, 2] = 0.0
    elif series.shape[0] > 0:
        entries = working * k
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
    failing,
    fail_step,
):
    """Window sums by robot group (``by_group`` (G, 4), ``robot_group`` (N,): error
    [d_max], age [steps], informed and working robot-target-steps) and by hop count
    (``hop_counts``), for a window step; over working robots only when ``failing``
    (:func:`measure_step`)."""
    k, n = stamp.shape
    inv_d_max = 1.0 / d_max
    per_group = by_group.shape[0] > 0
    histogram = hop_counts.shape[0] > 0
    for t in range(k):
        target_x = targets_pos[t, step, 0]
        target_y = targets_pos[t, step, 1]
        for i in range(n):
            if failing and fail_step[i] <= step:
                continue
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
                by_group[g, BY_WORKING] += 1


@njit(cache=True, error_model="numpy")
def measure_priors(step, value, stamp, prior_values, targets_pos, estimator, side, d_max, dt,
                   by_prior):  # fmt: skip
    """Add a window step's :data:`PRIOR_SUMS` under each other prior to ``by_prior`` (P, 4).

    The run's robots are uninformed (stamp -1 until they sense or are told); under a
    prior stamped 0 they would instead hold ``prior_values`` (P, K, N, 4) until then.
    Every sensed stamp is above both, and a tie keeps a robot's own estimate, so the
    stamps, hops and sensed estimates evolve alike under every prior: only what an
    unsensed robot holds differs. The sums are made in :func:`measure_step`'s order, so
    that they equal a run under that prior bit for bit (one working team of robots by
    id, one target, no groups: :func:`~kinetrack.engine.plan.priors_alongside`).
    """
    k, n = stamp.shape
    inv_d_max = 1.0 / d_max
    for p in range(prior_values.shape[0]):
        prior = prior_values[p]
        err_sum = 0.0
        err_holding = 0.0
        age_holding = 0
        for t in range(k):
            target_x = targets_pos[t, step, 0]
            target_y = targets_pos[t, step, 1]
            target_err = 0.0
            for i in range(n):
                s = stamp[t, i]
                age = step - (s if s > 0 else 0)
                held = value if s >= 0 else prior
                e = robot_error(held, t, i, age, target_x, target_y, estimator, side, dt, inv_d_max)
                target_err += e
                err_holding += e
                age_holding += age
            err_sum += target_err
        by_prior[p, 0] += err_sum
        by_prior[p, 1] += err_holding
        by_prior[p, 2] += k * n
        by_prior[p, 3] += age_holding


def prior_metrics(acc: Accumulators, p: int, *facts) -> dict[str, float]:
    """The run's metrics under the ``p``-th prior measured alongside (:func:`measure_priors`):
    :func:`summarize` (``facts`` its arguments after ``acc``) of the window sums with that
    prior's :data:`PRIOR_SUMS`."""
    total = acc.total.copy()
    total[list(PRIOR_SUMS)] = acc.by_prior[p]
    return summarize(acc._replace(total=total), *facts)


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
    failures: bool = False,
) -> dict[str, float]:
    """Run metrics from the window sums ``acc`` (docs/model.md section 6 names).

    ``coverage`` is Lambda = sum_i pi r_c,i^2 / A and ``staleness`` is X = v_t aoi / d_max
    (``d_max`` the arena's diagonal unless given: a map's longest free distance).
    With K targets, ``error``, ``aoi``, ``informed_fraction``, ``fresh_fraction`` and
    ``staleness`` are means over targets, ``error_informed``, ``aoi_informed``, ``hops_mean``
    and ``relayed_fraction`` pool all robot-target pairs, and ``error_target_<k>`` and
    ``aoi_target_<k>`` are added when K > 1. ``groups`` (name, count) adds ``error_<name>``,
    ``aoi_<name>`` and ``informed_fraction_<name>``. ``failures`` (robots may fail): see
    :func:`_summarize_failures`; ``alive_fraction`` is the window's mean share of working
    robots (1 without failures). Quantities over an empty set are NaN.
    """
    total = _sums(acc.total)
    steps = total[ACC_STEPS]
    if failures:
        return _summarize_failures(acc, total, n_robots, dt, target_speed, arena_side,
                                   coverage, groups, d_max)  # fmt: skip
    robot_steps = steps * n_robots * n_targets
    window_seconds = steps * dt
    aoi = total[ACC_AGE] * dt / robot_steps
    pairs_possible = n_robots * (n_robots - 1) / 2
    metrics = _in_order(
        {
            "error": total[ACC_ERROR] / robot_steps,
            "aoi": aoi,
            "informed_fraction": total[ACC_INFORMED] / robot_steps,
            "fresh_fraction": total[ACC_FRESH] / robot_steps,
            "neighbors": 2.0 * total[ACC_PAIRS] / (steps * n_robots),
            "encounter_rate": 2.0 * total[ACC_ONSETS] / (n_robots * window_seconds),
            "pair_encounter_rate": (
                total[ACC_ONSETS] / (pairs_possible * window_seconds)
                if pairs_possible
                else math.nan
            ),
            "alive_fraction": 1.0,
            **_shared(total, dt, coverage, target_speed, aoi, arena_side, d_max),
        }
    )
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


def _summarize_failures(
    acc: Accumulators,
    total: list[float] | np.ndarray,
    n_robots: int,
    dt: float,
    target_speed: float,
    arena_side: float,
    coverage: float,
    groups: tuple[tuple[str, int], ...],
    d_max: float | None,
) -> dict[str, float]:
    """:func:`summarize` of a run whose robots may fail (docs/model.md, "Robot
    failures"): the team's means at each step over its working robots, averaged over the
    window (a step with no working robot counts as uninformed for ``error``,
    ``informed_fraction`` and ``fresh_fraction`` and is left out of the others); the
    ``*_informed``, hop and group columns pool the working robots' steps. ``total`` is
    ``acc.total`` as :func:`_sums` gives it."""
    per = _ratio
    steps = total[ACC_STEPS]
    alive_steps = total[ACC_WORKING_STEPS]
    aoi = per(total[ACC_MEAN_AGE] * dt, alive_steps)
    metrics = _in_order(
        {
            "error": total[ACC_MEAN_ERROR] / steps,
            "aoi": aoi,
            "informed_fraction": total[ACC_MEAN_INFORMED] / steps,
            "fresh_fraction": total[ACC_MEAN_FRESH] / steps,
            "neighbors": per(total[ACC_MEAN_NEIGHBORS], alive_steps),
            "encounter_rate": per(total[ACC_MEAN_ONSETS], alive_steps * dt),
            "pair_encounter_rate": per(total[ACC_ONSETS], total[ACC_WORKING_PAIRS] * dt),
            "alive_fraction": float(total[ACC_WORKING] / (steps * n_robots)),
            **_shared(total, dt, coverage, target_speed, aoi, arena_side, d_max),
        }
    )
    for t in range(acc.by_target.shape[0]):
        metrics[f"error_target_{t}"] = acc.by_target[t, BY_ERROR] / steps
        metrics[f"aoi_target_{t}"] = per(acc.by_target[t, BY_AGE] * dt, alive_steps)
    for g, (name, _) in enumerate(groups):
        entries = acc.by_group[g, BY_WORKING]
        metrics[f"error_{name}"] = per(acc.by_group[g, BY_ERROR], entries)
        metrics[f"aoi_{name}"] = per(acc.by_group[g, BY_AGE] * dt, entries)
        metrics[f"informed_fraction_{name}"] = per(acc.by_group[g, BY_INFORMED], entries)
    return metrics


def _sums(total: np.ndarray) -> list[float] | np.ndarray:
    """The window sums ``total`` as Python floats once a window step is measured: the
    same IEEE arithmetic as numpy's scalars at a fraction of the cost, and no
    denominator of a metric is then 0. Before that, numpy's scalars, whose 0/0 gives
    the NaN of an empty window."""
    return total.tolist() if total[ACC_STEPS] else total


def _shared(total, dt, coverage, target_speed, aoi, arena_side, d_max) -> dict[str, float]:
    """The metrics both summaries compute alike: the pooled ones (over robot-steps that
    hold an estimate, or informed ones), Lambda, X from the run's AoI, and the onsets."""
    holding, informed = total[ACC_HOLDING], total[ACC_INFORMED]
    return {
        "error_informed": _ratio(total[ACC_ERROR_INFORMED], holding),
        "aoi_informed": _ratio(total[ACC_AGE_HOLDING] * dt, holding),
        "coverage": coverage,
        "staleness": float(theory.staleness(target_speed, aoi, arena_side, d_max)),
        "hops_mean": _ratio(total[ACC_HOPS], informed),
        "relayed_fraction": _ratio(total[ACC_RELAYED], informed),
        "onsets": total[ACC_ONSETS],
    }


def _in_order(metrics: dict[str, float]) -> dict[str, float]:
    """``metrics`` in record order (:data:`METRIC_UNITS`)."""
    return {name: metrics[name] for name in METRIC_UNITS}


def _ratio(numerator: float, denominator: float) -> float:
    """``numerator / denominator``, NaN when the denominator is 0 (an empty set)."""
    return numerator / denominator if denominator else math.nan
