"""Robot failures (docs/model.md, "Robot failures"): a failed robot stops for good.

Robot ``i`` fails at a time ``T_i`` drawn when the run starts
(:func:`kinetrack.engine.state.failure_steps`); from its ``fail_step``, the first step
``k`` with ``k dt >= T_i``, it neither moves, senses nor exchanges, and the team's
metrics leave it out. Sensing, the pair search and the metrics skip it themselves (one
test each, on ``fail_step``); this module holds the steps that are the failure's own.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def stop_failed(step, pos, prev_pos, fail_step):
    """After the move of ``step``: a failed robot (``fail_step`` (N,) at ``step`` or
    earlier) is put back where it was, ``prev_pos`` (N, 2) [m], so it never moves
    again. Returns the number of robots still working."""
    working = 0
    for i in range(pos.shape[0]):
        if fail_step[i] <= step:
            pos[i, 0] = prev_pos[i, 0]
            pos[i, 1] = prev_pos[i, 1]
        else:
            working += 1
    return working


@njit(cache=True, error_model="numpy")
def oracle_groups(step, parent, failing, fail_step):
    """The oracle's one group, as labels in ``parent`` (N,): every working robot takes
    the label of the first working slot; a failed robot is a group of its own (it gives
    and takes nothing)."""
    n = parent.shape[0]
    if not failing:
        for i in range(n):
            parent[i] = 0
        return
    first = -1
    for i in range(n):
        if fail_step[i] > step and first < 0:
            first = i
    for i in range(n):
        parent[i] = first if fail_step[i] > step else i
