"""The option families' codes: each family is an ``IntEnum`` whose members are the
compiled kernels' integer codes, and whose lower-case names are the scenario's allowed
values. This is the one home of both: :mod:`kinetrack.config` takes its choices from here,
and the kernels their constants.

Examples
--------
>>> from kinetrack.codes import PROTOCOLS, ProtocolCode, code
>>> PROTOCOLS
('pairwise', 'flood', 'none', 'oracle')
>>> code(ProtocolCode, "flood"), int(ProtocolCode.ORACLE)
(1, 3)
"""

from __future__ import annotations

import enum


class ProtocolCode(enum.IntEnum):
    """Exchange protocols (docs/model.md section 3)."""

    PAIRWISE = 0
    FLOOD = 1
    NONE = 2
    ORACLE = 3


class RobotMotionCode(enum.IntEnum):
    """Robot motion models (docs/model.md section 2); the engine adds two team codes of
    its own (:data:`ROBOT_REPLAY`, :data:`MIXED_MOTION`)."""

    CRW = 0
    LAWNMOWER = 1
    RENDEZVOUS = 2


class TargetMotionCode(enum.IntEnum):
    """Target motion models (docs/model.md section 2)."""

    CRW = 0
    BILLIARD = 1
    WAYPOINT = 2


class PriorCode(enum.IntEnum):
    """What robots know at the start (docs/model.md section 4)."""

    UNINFORMED = 0
    BRIEFED = 1
    UNIFORM = 2


class EstimatorCode(enum.IntEnum):
    """How a held estimate is used (docs/model.md section 5)."""

    LAST = 0
    CONSTANT_VELOCITY = 1


def names(family: type[enum.IntEnum]) -> tuple[str, ...]:
    """The allowed values of a family: its members' names in lower case, in code order."""
    return tuple(member.name.lower() for member in sorted(family))


def code(family: type[enum.IntEnum], name: str) -> int:
    """The kernel code of the value ``name`` of ``family``."""
    return int(family[name.upper()])


PROTOCOLS = names(ProtocolCode)
ROBOT_MOTIONS = names(RobotMotionCode)
TARGET_MOTIONS = names(TargetMotionCode)
PRIORS = names(PriorCode)
ESTIMATORS = names(EstimatorCode)

ROBOT_REPLAY = len(RobotMotionCode)
"""The engine's team motion code for positions copied from logged tracks."""
MIXED_MOTION = -1
"""The engine's team motion code for robots that do not all share one motion model."""
WALKING_MOTIONS = frozenset({"crw", "rendezvous"})
"""Robot motions that draw heading noise (the rest follow lanes, routes or logs)."""
