"""Every per-robot array of the engine, declared once.

A :class:`RobotField` names one array of N robots (or of N robots and K targets): its
dtype, how many values each robot has, its default, whether it moves with the robot when
the slots are put in cell order, and which :class:`~kinetrack.config.RobotGroup` field
sets it group by group. From these lists come the containers of
:mod:`kinetrack.engine.state` (``Team``, ``Estimates`` and the per-robot part of
``Workspace``), the group expansion, what :class:`~kinetrack.engine.storage.Reorder`
moves, and the memory estimate (:func:`robot_bytes`). Adding a per-robot option starts
here: one entry, and every one of those follows.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from kinetrack.codes import RobotMotionCode, code

NEVER = np.iinfo(np.int64).max // 4
"""``fail_step`` of a robot that never fails (beyond any run's steps)."""


@dataclass(frozen=True)
class RobotField:
    """One per-robot array.

    name : the container's attribute
    dtype : numpy dtype of its values
    width : values per robot (1 for an (N,) array, 2 for (N, 2) positions ...)
    default : the value of every robot before draws or groups set it
    sorted : moves with its robot when the slots are renumbered (false: by robot id, or
        rewritten every step)
    constant : never changes during a run (so an array holding one value for every robot
        need not move at all)
    group : the :class:`~kinetrack.config.RobotGroup` field that sets it, group by group
    encode : turns that group value into the array's (a motion name into its code)
    per_target : one array row per target, (K, N, width), for the estimates and the
        exchange's scratch
    readers : robot motions that read it (empty: every robot); a team with none of them
        never moves it
    when : ``"groups"`` or ``"sorting"``: allocated only for teams of radii that differ
        (or that fail), or kept in cell order; else (0,)
    doc : what it holds, with units
    """

    name: str
    dtype: Any
    width: int = 1
    default: float | int = 0
    sorted: bool = True
    constant: bool = False
    group: str | None = None
    encode: Callable[[Any], Any] | None = None
    per_target: bool = False
    readers: tuple[str, ...] = ()
    when: str | None = None
    doc: str = ""

    @property
    def bytes_per_robot(self) -> int:
        """Bytes one robot (and, ``per_target``, one target) adds."""
        return np.dtype(self.dtype).itemsize * self.width

    def allocate(self, n_robots: int, n_targets: int = 1) -> np.ndarray:
        """The array for ``n_robots`` (and ``n_targets``) at its default."""
        shape: tuple[int, ...] = (n_robots,) if self.width == 1 else (n_robots, self.width)
        if self.per_target:
            shape = (n_targets, *shape)
        if self.default == 0:  # the common case, and several times faster than full
            return np.zeros(shape, dtype=self.dtype)
        return np.full(shape, self.default, dtype=self.dtype)


_float, _int = np.float64, np.int64
_mower = ("lawnmower",)

TEAM_FIELDS: tuple[RobotField, ...] = (
    RobotField("pos", _float, 2, doc="position [m] in [0, L]^2"),
    RobotField("prev_pos", _float, 2, sorted=False, doc="position one step earlier [m]"),
    RobotField("heading", _float, doc="CRW heading [rad]"),
    RobotField("speed", _float, constant=True, group="robot_speed", doc="speed v_r [m/s]"),
    RobotField(
        "sense_radius", _float, constant=True, group="sense_radius", doc="sensing radius [m]"
    ),
    RobotField(
        "comm_radius", _float, constant=True, group="comm_radius", doc="communication radius [m]"
    ),
    RobotField(
        "motion",
        _int,
        constant=True,
        group="robot_motion",
        encode=functools.partial(code, RobotMotionCode),
        doc="motion code (models/motion.py)",
    ),  # fmt: skip
    RobotField("group", _int, constant=True, doc="group index"),
    RobotField("robot_id", _int, doc="the robot in each slot"),
    RobotField("slot_of", _int, sorted=False, doc="the slot of each robot id"),
    RobotField(
        "lane_axis", _int, constant=True, readers=_mower, doc="lawnmower lanes: 0 along x, 1 y"
    ),
    RobotField(
        "lane_forward",
        _int,
        default=1,
        constant=True,
        readers=_mower,
        doc="direction of lane 0: +1 or -1",
    ),  # fmt: skip
    RobotField("lane_count", _int, 1, 1, constant=True, readers=_mower, doc="number of lanes"),
    RobotField(
        "lane_offset", _float, constant=True, readers=_mower, doc="first lane's coordinate [m]"
    ),
    RobotField(
        "lane_phase", _float, constant=True, readers=_mower, doc="starting arc on the cycle [m]"
    ),
    RobotField(
        "fail_step",
        _int,
        default=NEVER,
        constant=True,
        doc="first step at which the robot no longer works (NEVER: it does not fail)",
    ),  # fmt: skip
)
"""The team's arrays (:class:`~kinetrack.engine.state.Team`), (N,) or (N, width), in slot
order."""

ESTIMATE_FIELDS: tuple[RobotField, ...] = (
    RobotField("value", _float, 4, per_target=True, doc="held x, y [m] and vx, vy [m/s]"),
    RobotField(
        "stamp",
        _int,
        default=-1,
        per_target=True,
        doc="step it was sensed at; 0 for a prior, -1 for none",
    ),  # fmt: skip
    RobotField("hops", _int, per_target=True, doc="handovers since it was sensed"),
)
"""What each robot holds of each target (:class:`~kinetrack.engine.state.Estimates`),
(K, N) or (K, N, 4), target-major so that each target's pass reads contiguous memory."""

WORKSPACE_FIELDS: tuple[RobotField, ...] = (
    RobotField("cell_robots", _int, sorted=False, doc="robots in cell order"),
    RobotField("sorted_pos", _float, 2, sorted=False, doc="positions in cell order [m]"),
    RobotField("sorted_cell", _int, sorted=False, doc="cells in cell order"),
    RobotField("sorted_comm", _float, sorted=False, when="groups", doc="r_c in cell order [m]"),
    RobotField("source", _int, per_target=True, sorted=False, doc="whose estimate to adopt"),
    RobotField("best", _int, per_target=True, sorted=False, doc="the best stamp on offer"),
    RobotField("parent", _int, sorted=False, doc="union-find parent of the flood's groups"),
    RobotField("group_stamp", _int, sorted=False, doc="a group's best stamp"),
    RobotField("group_robot", _int, sorted=False, doc="a group's root, or holder"),
    RobotField("gathered", _float, 4, per_target=True, sorted=False, doc="adopted values"),
    RobotField(
        "gathered_stamp", _int, 2, per_target=True, sorted=False, doc="adopted stamp and hops"
    ),
    RobotField("changed", _int, 2, per_target=True, sorted=False, doc="(target, robot) adopted"),
    RobotField("turn_row", _float, sorted=False, when="sorting", doc="a step's turns by slot"),
    RobotField(
        "stamp_order",
        _int,
        per_target=True,
        sorted=False,
        doc="robot ids, freshest estimate of each target first (kept)",
    ),
)
"""The per-robot scratch of the pair search and the exchange
(:class:`~kinetrack.engine.state.Workspace`); ``per_target`` ones are laid out (K, N) or
(N K, width) (the exchange's gather lists)."""

CELL_BYTES_PER_ROBOT = 4 * 8
"""The neighbour grid's ``cell_start``: at most about 4 N cells of int64
(:func:`kinetrack.engine.plan.grid_shape`)."""


def group_values(field: RobotField, groups, counts: list[int]) -> np.ndarray:
    """``field`` for robots numbered group by group: each group's value repeated."""
    encode = field.encode or (lambda value: value)
    values = np.asarray([encode(getattr(g, field.group)) for g in groups], dtype=field.dtype)
    return np.repeat(values, counts)


def needed(field: RobotField, *, groups: bool, sorting: bool) -> bool:
    """Whether a run allocates ``field`` at full size (see :attr:`RobotField.when`)."""
    return (
        field.when is None
        or (field.when == "groups" and groups)
        or (field.when == "sorting" and sorting)
    )


@functools.lru_cache(maxsize=64)
def robot_bytes(n_targets: int, *, groups: bool, sorting: bool) -> int:
    """Bytes each robot costs a run: its team arrays, its estimates of ``n_targets``
    targets, its scratch and its share of the neighbour grid; robots kept in cell order
    (``sorting``) also keep a spare copy of every array that moves
    (:class:`~kinetrack.engine.storage.Reorder`)."""
    total = CELL_BYTES_PER_ROBOT
    for field in (*TEAM_FIELDS, *ESTIMATE_FIELDS, *WORKSPACE_FIELDS):
        if not needed(field, groups=groups, sorting=sorting):
            continue
        size = field.bytes_per_robot * (n_targets if field.per_target else 1)
        spare = sorting and field.sorted and field in (*TEAM_FIELDS, *ESTIMATE_FIELDS)
        total += size * (2 if spare else 1)
    return total
