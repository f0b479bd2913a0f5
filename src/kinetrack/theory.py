"""Closed forms of the kinetic theory (docs/model.md section 9).

All rates are per second; lengths in metres; speeds in m/s.
"""

from __future__ import annotations

import math

import numpy as np

GEOMETRY_ERROR = (
    (2.0 + math.sqrt(2.0) + 5.0 * math.log(1.0 + math.sqrt(2.0))) / 15.0 / math.sqrt(2.0)
)
"""e_inf: mean distance of two independent uniform points in a square over its diagonal."""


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


def staleness(target_speed, aoi, arena_side):
    """Normalized staleness X = v_t AoI / d_max (the one formula the engine also uses)."""
    return np.asarray(target_speed) * np.asarray(aoi) / diagonal(np.asarray(arena_side))
