"""Estimators (MODEL.md section 3): how a robot turns its held estimate into a position.

``last`` (code 0) uses the held position; ``constant_velocity`` (code 1) extrapolates it
by the observed target velocity times the estimate's age, clipped to the arena.
"""

from __future__ import annotations

from numba import njit

ESTIMATOR_CODES = {"last": 0, "constant_velocity": 1}


@njit(cache=True, error_model="numpy", inline="always")
def predicted_position(estimate, i, age_seconds, kind, side):
    """Robot ``i``'s estimated target position [m] from its row ``(x, y, vx, vy)``."""
    x = estimate[i, 0]
    y = estimate[i, 1]
    if kind == 1:
        x = min(max(x + estimate[i, 2] * age_seconds, 0.0), side)
        y = min(max(y + estimate[i, 3] * age_seconds, 0.0), side)
    return x, y
