"""Estimators (docs/model.md section 3): how a robot turns its held estimate into a position.

``last`` (code 0) uses the held position; ``constant_velocity`` (code 1) extrapolates it
by the observed target velocity times the estimate's age, clipped to the arena.
"""

from __future__ import annotations

from numba import njit

from kinetrack.codes import EstimatorCode

CONSTANT_VELOCITY = int(EstimatorCode.CONSTANT_VELOCITY)


@njit(cache=True, error_model="numpy", inline="always")
def predicted_position(x, y, vx, vy, age_seconds, kind, side):
    """Estimated target position [m] from a held estimate ``(x, y, vx, vy)`` of a given age
    (scalars only, so the per-robot call costs nothing in the measurement loop)."""
    if kind == CONSTANT_VELOCITY:
        x = min(max(x + vx * age_seconds, 0.0), side)
        y = min(max(y + vy * age_seconds, 0.0), side)
    return x, y
