"""Closed forms of the kinetic theory (docs/model.md section 9).

All rates are per second; lengths in metres; speeds in m/s. The functions take numbers
or numpy arrays (broadcast together) and return the same.

Examples
--------
The paper's base condition on the regime map, and its AoI if every encounter brought a
fresh estimate:

>>> from kinetrack import theory
>>> coverage = theory.coverage(n_robots=40, comm_radius=10.0, arena_side=100.0)
>>> round(float(coverage), 4)  # Lambda
1.2566
>>> round(float(theory.ideal_aoi(2.0, 10.0, coverage)), 2)  # seconds
4.91
>>> round(float(theory.staleness(2.0, aoi=20.0, arena_side=100.0)), 3)  # X
0.283
"""

from __future__ import annotations

import math

import numpy as np

GEOMETRY_ERROR = (
    (2.0 + math.sqrt(2.0) + 5.0 * math.log(1.0 + math.sqrt(2.0))) / 15.0 / math.sqrt(2.0)
)
"""e_inf: mean distance of two independent uniform points in a square over its diagonal."""

GEOMETRY_STALENESS = 1.0
"""X at and above which the geometry limit binds: the target crosses the arena in one
mean age of information, and error saturates toward e_inf (docs/model.md section 7)."""


def finite_box_factor(comm_radius, arena_side):
    """Correction c = 1 - 4 r_c/(pi L) + r_c^2/(pi L^2) of the lemma in a finite square.

    The lemma counts pairs whose separation crosses ``r_c`` as if the separation of two
    robots were spread uniformly over the plane, with density ``1/A`` at every distance.
    In a bounded square it is not: the separation of two independent uniform points has
    density ``g(r) = (2 pi r / A) * (1 - 4 r/(pi L) + r^2/(pi L^2))`` for ``r <= L``
    (pairs near a wall have fewer partners at distance ``r``), so pairs at separation
    ``r_c`` are rarer than ``2 pi r_c / A`` by exactly the factor ``c``. The rate
    of crossings into the disk scales with that density, hence measured rates follow
    ``c * lambda_enc`` (about 0.87 of the lemma at the base condition, r_c/L = 0.1).
    """
    ratio = np.asarray(comm_radius, dtype=float) / np.asarray(arena_side, dtype=float)
    return 1.0 - 4.0 * ratio / math.pi + ratio**2 / math.pi


def pair_encounter_rate(robot_speed, comm_radius, arena_side, finite_box: bool = True):
    """Pairwise encounter rate lambda_enc = 8 v_r r_c / (pi A) [1/s] (the lemma).

    With ``finite_box`` (default) the rate is multiplied by :func:`finite_box_factor`.
    """
    rate = (
        8.0
        * np.asarray(robot_speed)
        * np.asarray(comm_radius)
        / (math.pi * np.asarray(arena_side, dtype=float) ** 2)
    )
    return rate * finite_box_factor(comm_radius, arena_side) if finite_box else rate


def per_robot_encounter_rate(
    n_robots, robot_speed, comm_radius, arena_side, finite_box: bool = True
):
    """Per-robot encounter rate lambda_i = (N - 1) lambda_enc [1/s]."""
    return (np.asarray(n_robots) - 1) * pair_encounter_rate(
        robot_speed, comm_radius, arena_side, finite_box
    )


def diagonal(arena_side):
    """d_max = L sqrt(2) [m]: the largest separation in the square arena."""
    return arena_side * math.sqrt(2.0)


def coverage(n_robots, comm_radius, arena_side):
    """Communication coverage Lambda = N pi r_c^2 / A."""
    return (
        np.asarray(n_robots)
        * math.pi
        * np.asarray(comm_radius) ** 2
        / np.asarray(arena_side, dtype=float) ** 2
    )


def ideal_aoi(robot_speed, comm_radius, coverage_value):
    """Ideal AoI pi^2 r_c / (8 v_r Lambda) [s]: one fresh update per encounter."""
    return (
        math.pi**2
        * np.asarray(comm_radius)
        / (8.0 * np.asarray(robot_speed) * np.asarray(coverage_value))
    )


def staleness(target_speed, aoi, arena_side, d_max=None):
    """Normalized staleness X = v_t AoI / d_max (the one formula the engine also uses);
    d_max is the arena's diagonal unless given (a map's longest free distance)."""
    scale = diagonal(np.asarray(arena_side)) if d_max is None else np.asarray(d_max)
    return np.asarray(target_speed) * np.asarray(aoi) / scale


def mean_relative_speed(speed_a, speed_b):
    """Mean relative speed [m/s] of two movers with isotropic, independent headings.

    ``(2/pi) (v_a + v_b) E(k)`` with modulus ``k = 2 sqrt(v_a v_b) / (v_a + v_b)`` and E
    the complete elliptic integral of the second kind (scipy's ``ellipe`` takes
    ``m = k^2``). Equal speeds give ``4 v / pi``, the lemma's case.
    """
    from scipy.special import ellipe

    a = np.asarray(speed_a, dtype=float)
    b = np.asarray(speed_b, dtype=float)
    total = a + b
    modulus_squared = np.where(total > 0, 4.0 * a * b / np.where(total > 0, total, 1.0) ** 2, 0.0)
    return 2.0 / math.pi * total * ellipe(modulus_squared)


def mixed_pair_rate(speed_a, speed_b, comm_radius, arena_side, finite_box: bool = True):
    """Encounter rate [1/s] of one pair with speeds ``v_a``, ``v_b``: ``2 r_c v_rel / A``
    (times :func:`finite_box_factor` by default); equals :func:`pair_encounter_rate`
    for equal speeds."""
    side = np.asarray(arena_side, dtype=float)
    rate = 2.0 * np.asarray(comm_radius) * mean_relative_speed(speed_a, speed_b) / side**2
    return rate * finite_box_factor(comm_radius, arena_side) if finite_box else rate


def team_onset_rate(groups, arena_side, finite_box: bool = True) -> float:
    """Total pair-onset rate [1/s] of a team of groups, the lemma summed over pairs.

    ``groups``: ``(count, speed, comm_radius)`` per group; a pair meets within the
    smaller of its two radii (docs/model.md, "Robot groups").
    """
    total = 0.0
    for a, (count_a, speed_a, radius_a) in enumerate(groups):
        for b, (count_b, speed_b, radius_b) in enumerate(groups):
            if b < a:
                continue
            pairs = count_a * (count_a - 1) / 2 if a == b else count_a * count_b
            radius = min(radius_a, radius_b)
            total += pairs * float(
                mixed_pair_rate(speed_a, speed_b, radius, arena_side, finite_box)
            )
    return total


def _pair_kinds(groups, arena_side):
    """``(pairs, rate, radius, relative speed)`` for each kind of pair of a team of groups
    ``(count, speed, comm_radius)`` (the lemma without the finite-box factor)."""
    kinds = []
    for a, (count_a, speed_a, radius_a) in enumerate(groups):
        for b, (count_b, speed_b, radius_b) in enumerate(groups[a:], start=a):
            pairs = count_a * (count_a - 1) / 2 if a == b else count_a * count_b
            radius = min(radius_a, radius_b)
            relative = float(mean_relative_speed(speed_a, speed_b))
            kinds.append((pairs, 2.0 * radius * relative / arena_side**2, radius, relative))
    return kinds


def ideal_aoi_team(groups, arena_side) -> float:
    """Ideal AoI [s] of a team of groups ``(count, speed, comm_radius)``: ``1 / (N
    lambda_pair)`` with lambda_pair the mean lemma rate over the team's pairs; equals
    :func:`ideal_aoi` for one group (a team of one robot uses that formula)."""
    count = sum(g[0] for g in groups)
    kinds = _pair_kinds(groups, arena_side)
    pairs = sum(k[0] for k in kinds)
    if pairs == 0:
        _, speed, radius = groups[0]
        return float(ideal_aoi(speed, radius, count * math.pi * radius**2 / arena_side**2))
    mean_rate = sum(k[0] * k[1] for k in kinds) / pairs
    return 1.0 / (count * mean_rate)


def contact_delivery(link_success, comm_radius, relative_speed, dt, nodes: int = 64) -> float:
    """Chance that a contact exchanges at least once when each step's link succeeds with
    probability p: ``E[1 - (1 - p)^d]`` over straight crossings of the radio disk at the
    mean relative speed, with uniform impact parameter ``b`` (``d = 2 r_c sqrt(1 - b^2) /
    (v_rel dt)`` steps). An approximation: real paths turn, so contacts last longer."""
    if link_success >= 1.0:
        return 1.0
    if link_success <= 0.0:
        return 0.0
    b, w = np.polynomial.legendre.leggauss(nodes)
    b = 0.5 * (b + 1.0)
    steps = np.maximum(1.0, 2.0 * comm_radius * np.sqrt(1.0 - b**2) / (relative_speed * dt))
    return float(0.5 * np.sum(w * -np.expm1(steps * math.log1p(-link_success))))


def team_contact_delivery(groups, arena_side, link_success, dt) -> float:
    """:func:`contact_delivery` averaged over a team's pairs, weighted by their rates."""
    kinds = _pair_kinds(groups, arena_side)
    total = sum(k[0] * k[1] for k in kinds)
    if total == 0:
        return float(link_success >= 1.0)
    return sum(k[0] * k[1] * contact_delivery(link_success, k[2], k[3], dt) for k in kinds) / total


def gamma_paths(hops_mean, encounter_rate, robot_speed, comm_radius, coverage_value):
    """Gamma estimated from lineage (docs/model.md, "Lineage"): ``(1 + h) / (lambda_i *
    ideal AoI)``.

    An estimate that reached a robot over ``h`` handovers has waited, on average, one
    inter-encounter time ``1/lambda_i`` before each handover and is held for one more
    before the next refresh, so its age is about ``(1 + h) / lambda_i``, with
    ``lambda_i`` the measured per-robot ``encounter_rate``. Dividing by the ideal AoI
    (one fresh update per encounter at the lemma's rate) gives the predicted Gamma.
    """
    ideal = ideal_aoi(robot_speed, comm_radius, coverage_value)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (1.0 + np.asarray(hops_mean, dtype=float)) / (np.asarray(encounter_rate) * ideal)


def gamma_measured(aoi, robot_speed, comm_radius, coverage_value):
    """Gamma = measured AoI / ideal AoI (docs/model.md section 9)."""
    return np.asarray(aoi) / ideal_aoi(robot_speed, comm_radius, coverage_value)


def compare_gamma(records):
    """Measured Gamma beside :func:`gamma_paths` for a run table (homogeneous teams).

    ``records``: a DataFrame with ``aoi``, ``hops_mean``, ``encounter_rate``,
    ``robot_speed``, ``comm_radius`` and ``coverage``. Returns a copy with
    ``gamma_measured``, ``gamma_paths`` and their ``gamma_ratio`` (paths / measured).
    """
    out = records.copy()
    args = (out["robot_speed"], out["comm_radius"], out["coverage"])
    out["gamma_measured"] = gamma_measured(out["aoi"], *args)
    out["gamma_paths"] = gamma_paths(out["hops_mean"], out["encounter_rate"], *args)
    out["gamma_ratio"] = out["gamma_paths"] / out["gamma_measured"]
    return out


def expected_alive_fraction(failure_rate, dt, n_steps, window_steps):
    """Expected ``alive_fraction`` of robots failing at ``failure_rate`` [1/s]: the mean of
    the survival ``exp(-lambda k dt)`` over the window's steps ``k`` (docs/model.md,
    "Robot failures"); an array of rates gives an array."""
    rate = np.asarray(failure_rate, dtype=float)
    k = np.arange(n_steps - window_steps + 1, n_steps + 1) * dt
    return np.exp(-rate[..., None] * k).mean(axis=-1)
