"""Robots kept in cell order, for large teams (docs/model.md section 14, "Large teams").

From :data:`~kinetrack.engine.plan.SORT_THRESHOLD` robots on, the engine stores the
robots in the order of the neighbour grid's cells, re-sorted every few steps, so that a
robot's neighbours sit nearby in memory. Between sorts the paper's model does not
rebuild the cell list at all: the grid's cells are ``r_c + skin`` wide, and while no
robot has moved more than ``skin / 2`` since the sort (:func:`track_drift`), two robots
now within ``r_c`` were in the same or adjacent cells at the sort, so the sort's cells
still find every pair (:func:`visit_pairs_sorted`). When a robot might have moved
further, the step builds the cell list afresh. Either way the same pairs are found, and
results never depend on the storage order or on when the engine sorts.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kinetrack.codes import RobotMotionCode
from kinetrack.engine.fields import TEAM_FIELDS
from kinetrack.engine.pairs import STATUS_ESCAPED, STATUS_OK, lean_pairs
from kinetrack.engine.state import Estimates, Team
from kinetrack.models.motion import crw_move

SEARCH_IN_PLACE = 0  # Workspace.searches: steps searched on the sort's cells
SEARCH_FRESH = 1  # ... and on a cell list built afresh


@njit(cache=True, error_model="numpy")
def track_drift(pos, prev_pos, side, drift):
    """Add this step's largest robot displacement [m] to ``drift[0]``, a bound on how far
    any robot has moved since the sort. Returns ``STATUS_ESCAPED`` when a robot is
    outside ``[0, side]^2`` (the check a cell-list build would make)."""
    largest = 0.0
    for i in range(pos.shape[0]):
        x = pos[i, 0]
        y = pos[i, 1]
        if not (0.0 <= x <= side and 0.0 <= y <= side):
            return STATUS_ESCAPED
        dx = x - prev_pos[i, 0]
        dy = y - prev_pos[i, 1]
        largest = max(largest, dx * dx + dy * dy)
    drift[0] += math.sqrt(largest)
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def walk_in_cell_order(
    pos, prev_pos, heading, turns_by_id, robot_id, turn_row, speed, turn_noise, dt, side, drift
):  # fmt: skip
    """:func:`~kinetrack.models.motion.crw_step` of a team of walkers kept in cell order,
    fused with keeping ``prev_pos`` and :func:`track_drift` (one pass over the robots
    instead of three). ``turns_by_id`` (N,) holds this step's draws by robot id; they are
    gathered into ``turn_row`` (N,) in slot order first, by a tight loop that keeps many
    reads in flight (read inside the walk, each would wait for memory in turn). Returns
    ``STATUS_OK`` or ``STATUS_ESCAPED``."""
    for i in range(pos.shape[0]):
        turn_row[i] = turns_by_id[robot_id[i]]
    kick = turn_noise * math.sqrt(dt)
    largest = 0.0
    escaped = False
    for i in range(pos.shape[0]):
        x0 = pos[i, 0]
        y0 = pos[i, 1]
        prev_pos[i, 0] = x0
        prev_pos[i, 1] = y0
        x, y, h = crw_move(x0, y0, heading[i], turn_row[i], speed[i], kick, dt, side)
        pos[i, 0] = x
        pos[i, 1] = y
        heading[i] = h
        escaped |= not (0.0 <= x <= side and 0.0 <= y <= side)
        largest = max(largest, (x - x0) * (x - x0) + (y - y0) * (y - y0))
    drift[0] += math.sqrt(largest)
    return STATUS_ESCAPED if escaped else STATUS_OK


@njit(cache=True, error_model="numpy")
def visit_pairs_sorted(
    prev_pos, comm_radius, cells_per_side, cell_start, slot_cell, pos, robot_id, protocol,
    stamp, source, best, parent, count_onsets,
):  # fmt: skip
    """:func:`~kinetrack.engine.pairs.visit_pairs_lean` for robots kept in cell order,
    on the sort's cells: ``slot_cell`` (N,) is each slot's cell at the sort and
    ``cell_start`` the sort's cell ranges; positions are read in place. Ties in stamp go
    to the lower robot id. Returns ``(pairs, onsets)``."""
    return lean_pairs(
        True, True, prev_pos, comm_radius, cells_per_side, cell_start, slot_cell, pos,
        slot_cell, robot_id, protocol, stamp, source, best, parent, count_onsets,
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def visit_pairs_fresh(
    prev_pos, comm_radius, cells_per_side, cell_start, cell_robots, sorted_pos, sorted_cell,
    robot_id, protocol, stamp, source, best, parent, count_onsets,
):  # fmt: skip
    """:func:`visit_pairs_sorted` on a cell list built this step (the cell list's own
    order, through ``cell_robots``)."""
    return lean_pairs(
        False, True, prev_pos, comm_radius, cells_per_side, cell_start, cell_robots,
        sorted_pos, sorted_cell, robot_id, protocol, stamp, source, best, parent,
        count_onsets,
    )  # fmt: skip


def unmoved_fields(team: Team) -> frozenset[str]:
    """Team arrays that a permutation may leave in place (from
    :data:`~kinetrack.engine.fields.TEAM_FIELDS`): those not sorted with the robots
    (``prev_pos``, rewritten every step; ``slot_of``, by id), constant arrays holding one
    value for every robot, and arrays only robot motions absent from the team read (the
    lanes of a team with no mowers)."""
    motions = {RobotMotionCode(int(c)).name.lower() for c in np.unique(team.motion)}
    keep = set()
    for field in TEAM_FIELDS:
        array = getattr(team, field.name)
        if not field.sorted:
            keep.add(field.name)
        elif field.readers and not motions.intersection(field.readers):
            keep.add(field.name)
        elif field.constant and array.size and np.all(array == array.flat[0]):
            keep.add(field.name)
    return frozenset(keep)


@njit(cache=True, error_model="numpy")
def _gather(array, order, out):
    """``out[s] = array[order[s]]`` along the first axis of (N, C) arrays."""
    for s in range(order.shape[0]):
        o = order[s]
        for c in range(array.shape[1]):
            out[s, c] = array[o, c]


@njit(cache=True, error_model="numpy")
def _number_slots(robot_id, slot_of):
    """``slot_of[robot_id[s]] = s``: the slot of each robot id."""
    for s in range(robot_id.shape[0]):
        slot_of[robot_id[s]] = s


def _moved(
    array: np.ndarray, order: np.ndarray, axis: int, out: np.ndarray | None = None
) -> np.ndarray:
    """``array`` taken at ``order`` along ``axis`` (0, or 1 for the (K, N, ...) estimate
    arrays), into ``out`` (a new array when None), by compiled passes: numpy's fancy
    indexing of a million robots costs several times more. The arrays are C-contiguous,
    so each part below reshapes to a view."""
    out = np.empty_like(array) if out is None else out
    for part, moved in zip(array, out, strict=True) if axis == 1 else [(array, out)]:
        n = part.shape[0]
        _gather(part.reshape(n, -1), order, moved.reshape(n, -1))
    return out


class Reorder:
    """Puts a team's containers in a new slot order: called with ``order``, it returns
    containers whose slot ``s`` holds what slot ``order[s]`` held (``slot_of`` updated),
    so that robots can be kept in cell order. The ``unmoved`` team arrays
    (:func:`unmoved_fields`, found at the first call when None) are kept as they are,
    which saves most of the copying. Each call writes into the arrays the call before
    replaced, so a run sorting every few steps allocates (and the system zeroes) no new
    memory: the arrays of an earlier ``Run.team`` are reused."""

    def __init__(self, unmoved: frozenset[str] | None = None) -> None:
        self.unmoved = unmoved
        self.spare: dict[tuple[str, str], np.ndarray] = {}

    def _move(self, kind: str, name: str, array: np.ndarray, order, axis: int) -> np.ndarray:
        moved = _moved(array, order, axis, self.spare.pop((kind, name), None))
        self.spare[(kind, name)] = array
        return moved

    def __call__(
        self, team: Team, estimates: Estimates, order: np.ndarray
    ) -> tuple[Team, Estimates]:
        if self.unmoved is None:
            self.unmoved = unmoved_fields(team)
        fields = {
            name: getattr(team, name)
            if name in self.unmoved
            else self._move("team", name, getattr(team, name), order, 0)
            for name in Team._fields
            if name != "slot_of"  # renumbered below
        }
        slot_of = team.slot_of
        _number_slots(fields["robot_id"], slot_of)
        moved = Estimates(
            *(
                self._move("estimates", name, getattr(estimates, name), order, 1)
                for name in Estimates._fields
            )
        )
        return Team(slot_of=slot_of, **fields), moved
