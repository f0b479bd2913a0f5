"""Validated scenario model: every parameter of docs/model.md sections 1 to 6.

All user-facing parameters are validated once, here, at the edge. Inside the engine the
data are trusted. Every validation problem is reported as one :class:`ConfigError` whose
message has the form ``"comm_radius must be > 0 (got -1.0)"``.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, model_validator

from kinetrack import theory
from kinetrack.codes import (  # noqa: F401  (the option families' allowed values, re-exported)
    ESTIMATORS,
    PRIORS,
    PROTOCOLS,
    ROBOT_MOTIONS,
    TARGET_MOTIONS,
)
from kinetrack.errors import (  # noqa: F401  (re-exported: the public home of these names)
    LENGTH_LIMIT,
    SEED_LIMIT,
    ConfigError,
    _nearest,
    _show,
    check_seed,
    describe_validation_error,
    read_mapping,
    read_text_file,
    require_count,
)
from kinetrack.maps import scenario as map_rules
from kinetrack.maps.names import MAP_NAMES

RobotMotion = Literal[ROBOT_MOTIONS]
TargetMotion = Literal[TARGET_MOTIONS]
Protocol = Literal[PROTOCOLS]
Prior = Literal[PRIORS]
Estimator = Literal[ESTIMATORS]

FAILURE_RATE_LIMIT = 1e6
"""Largest ``failure_rate`` [1/s] (a robot then fails within about a microsecond)."""
GROUP_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
RESERVED_GROUP_NAMES = ("informed",)  # error_informed and aoi_informed are team metrics
GROUP_FIELDS: tuple[str, ...] = (
    "robot_speed",
    "sense_radius",
    "comm_radius",
    "robot_motion",
    "failure_rate",
)
"""Per-robot fields a group may set; a group that omits one takes the scenario's value."""


class RobotGroup(BaseModel):
    """One group of identical robots in a mixed team (docs/model.md, "Robot groups").

    Lengths in metres, speeds in m/s. Its metrics appear as ``<metric>_<name>`` columns.
    A group given to a scenario as a table takes the scenario's values for the fields it
    leaves out.

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> team = make_scenario(groups=[
    ...     {"name": "scouts", "count": 16, "robot_speed": 3.0},
    ...     {"name": "relays", "count": 4, "comm_radius": 20.0},
    ... ])
    >>> team.n_robots, [g.comm_radius for g in team.groups]
    (20, [10.0, 20.0])
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field(description="group name: letters, digits, _; starts with a letter")
    count: int = Field(ge=1, le=10**15, description="robots in the group")
    robot_speed: float = Field(gt=0, le=LENGTH_LIMIT, description="robot speed [m/s]")
    sense_radius: float = Field(gt=0, le=LENGTH_LIMIT, description="sensing radius [m]")
    comm_radius: float = Field(gt=0, le=LENGTH_LIMIT, description="communication radius [m]")
    robot_motion: RobotMotion = Field(description="motion model of the group")
    failure_rate: float = Field(
        0.0, ge=0, le=FAILURE_RATE_LIMIT, description="failures per robot per second [1/s]"
    )

    @model_validator(mode="before")
    @classmethod
    def _no_booleans(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key, value in data.items():
                if isinstance(value, (bool, np.bool_)) and key != "robot_motion":
                    raise ValueError(f"{key} must be a number, not a boolean (got {value})")
        return data

    @model_validator(mode="after")
    def _check_name(self) -> RobotGroup:
        if not GROUP_NAME.fullmatch(self.name) or self.name in RESERVED_GROUP_NAMES:
            raise ValueError(
                "name must be 1-40 letters, digits or _, start with a letter, and not be "
                f"{', '.join(RESERVED_GROUP_NAMES)} (got {self.name!r})"
            )
        if self.name.startswith("target_"):
            raise ValueError(f"name must not start with 'target_' (got {self.name!r})")
        return self


class Scenario(BaseModel):
    """One simulated world: team, arena, motion, sensing, exchange and measurement.

    Defaults are the paper's base condition (docs/model.md section 10). Lengths in metres,
    speeds in m/s, times in seconds, angles in radians. Build one with
    :func:`make_scenario`, which turns every validation problem into one clear message.

    Examples
    --------
    >>> from kinetrack import Scenario
    >>> base = Scenario()
    >>> base.n_robots, base.n_steps, round(base.coverage, 4)
    (40, 2000, 1.2566)
    >>> base.replace(n_robots=80).coverage > base.coverage
    True
    """

    model_config = ConfigDict(
        extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False
    )

    n_robots: int = Field(40, ge=1, le=10**15, description="team size N")
    arena_side: float = Field(
        100.0, gt=0, le=LENGTH_LIMIT, description="side L of the square arena [m]"
    )
    comm_radius: float = Field(
        10.0, gt=0, le=LENGTH_LIMIT, description="communication radius r_c [m]"
    )
    sense_radius: float = Field(5.0, gt=0, le=LENGTH_LIMIT, description="sensing radius r_s [m]")
    robot_speed: float = Field(2.0, gt=0, le=LENGTH_LIMIT, description="robot speed v_r [m/s]")
    target_speed: float = Field(2.0, gt=0, le=LENGTH_LIMIT, description="target speed v_t [m/s]")
    dt: float = Field(0.1, gt=0, description="time step [s]")
    duration: float = Field(200.0, gt=0, description="run length [s], a whole number of steps")
    turn_noise: float = Field(0.5, ge=0, le=1e6, description="CRW heading noise [rad/sqrt(s)]")
    robot_motion: RobotMotion = Field("crw", description="robot motion model")
    target_motion: TargetMotion = Field("crw", description="target motion model")
    protocol: Protocol = Field("pairwise", description="exchange protocol")
    prior: Prior = Field("uninformed", description="robots' knowledge at t = 0")
    uninformed_error: float = Field(
        1.0, ge=0, le=1e6, description="error charged to a robot with no estimate [d_max]"
    )
    estimator: Estimator = Field("last", description="how a held estimate is used")
    obs_noise: float = Field(
        0.0, ge=0, le=LENGTH_LIMIT, description="std of sensing noise per axis [m]"
    )
    steady_fraction: float = Field(
        0.5, gt=0, le=1, description="trailing fraction of steps in the metric window"
    )
    tau_fresh: float | None = Field(
        None, gt=0, le=1e12, description="freshness threshold [s]; r_s / v_t when not given"
    )
    groups: tuple[RobotGroup, ...] | None = Field(
        None, description="robot groups (from a config file); the team is their union"
    )
    n_targets: int = Field(1, ge=1, le=10**6, description="number of targets K")
    bandwidth: int | None = Field(
        None, ge=1, le=10**6, description="estimates a robot may receive per step; unlimited"
    )
    link_success: float = Field(
        1.0, ge=0, le=1, description="probability that an in-range pair exchanges in a step"
    )
    rendezvous_point: tuple[float, float] | None = Field(
        None, description="rendezvous point [m] (from a config file); the arena centre"
    )
    obstacles: tuple[tuple[float, float, float, float], ...] | None = Field(
        None, description="axis-aligned obstacles [x0, y0, x1, y1] [m] (from a config file)"
    )
    map_name: Literal[MAP_NAMES] | None = Field(None, description="bundled map")
    map_seed: int = Field(0, ge=0, lt=SEED_LIMIT, description="seed of a generated map")
    map_file: str | None = Field(None, description="map file: ROS YAML, or PNG/PGM/NPY")
    map_resolution: float | None = Field(
        None, gt=0, le=LENGTH_LIMIT, description="map cell side [m]; side / 512 for obstacles"
    )
    line_of_sight: StrictBool = Field(False, description="links and sensing need clear sight")
    failure_rate: float = Field(
        0.0,
        ge=0,
        le=FAILURE_RATE_LIMIT,
        description="failures per robot per second [1/s]; a failed robot stops for good",
    )

    @model_validator(mode="before")
    @classmethod
    def _no_booleans(cls, data: Any) -> Any:
        # pydantic reads true as 1 for numbers; a boolean is never a count or a length.
        if isinstance(data, dict):
            for key, value in data.items():
                if isinstance(value, (bool, np.bool_)) and key in NUMERIC_FIELDS:
                    raise ValueError(f"{key} must be a number, not a boolean (got {value})")
            if isinstance(data.get("obstacles"), (list, tuple)):
                for index, rect in enumerate(data["obstacles"]):
                    if not isinstance(rect, (list, tuple)) or len(rect) != 4:
                        raise ValueError(
                            f"obstacles[{index}] must be 4 numbers [x0, y0, x1, y1] "
                            f"(got {_show(rect)})"
                        )
            if data.get("groups") is not None:
                data = _fill_groups(data)
            data = map_rules.fill_map_side(data)
        return data

    @model_validator(mode="after")
    def _check_consistency(self) -> Scenario:
        steps = self.duration / self.dt
        if not math.isfinite(steps):
            raise ValueError(
                f"dt must be large enough for duration / dt to be finite (got {self.dt:g})"
            )
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise ValueError(
                f"duration must be a whole number (>= 1) of steps of dt={self.dt} "
                f"(got {self.duration})"
            )
        if self.robot_speed * self.dt >= self.arena_side:
            raise ValueError(
                f"robot_speed must be < arena_side / dt = {self.arena_side / self.dt:g} "
                f"(got {self.robot_speed})"
            )
        if self.target_speed * self.dt >= self.arena_side:
            raise ValueError(
                f"target_speed must be < arena_side / dt = {self.arena_side / self.dt:g} "
                f"(got {self.target_speed})"
            )
        if self.rendezvous_point is not None:
            x, y = self.rendezvous_point
            if not (0.0 <= x <= self.arena_side and 0.0 <= y <= self.arena_side):
                raise ValueError(
                    f"rendezvous_point must lie in the arena [0, {self.arena_side:g}]^2 "
                    f"(got [{x:g}, {y:g}])"
                )
            if "rendezvous" not in {g.robot_motion for g in self.team_groups}:
                raise ValueError(
                    "rendezvous_point needs robots that meet there: robot_motion = "
                    "'rendezvous' for the team or a group (got no rendezvous robots)"
                )
        if self.groups is not None:
            names = [g.name for g in self.groups]
            repeated = sorted({n for n in names if names.count(n) > 1})
            if repeated:
                raise ValueError(f"groups must have distinct names (got {repeated[0]!r} twice)")
            for group in self.groups:
                if group.robot_speed * self.dt >= self.arena_side:
                    raise ValueError(
                        f"groups.{group.name}.robot_speed must be < arena_side / dt = "
                        f"{self.arena_side / self.dt:g} (got {group.robot_speed})"
                    )
        map_rules.check_map_fields(self)
        if not self.coverage > 0.0:
            raise ValueError(
                f"comm_radius must be large enough for coverage N pi r_c^2 / L^2 to be > 0 "
                f"in float64 (got {self.comm_radius:g} with arena_side {self.arena_side:g})"
            )
        return self

    # ---- derived quantities (docs/model.md sections 1, 6) -----------------------------------
    @property
    def n_steps(self) -> int:
        """Number of time steps, ``duration / dt``."""
        return int(round(self.duration / self.dt))

    @property
    def window_steps(self) -> int:
        """Steps in the steady-state window: ``ceil(steady_fraction * n_steps)``, >= 1."""
        return max(1, min(self.n_steps, math.ceil(self.steady_fraction * self.n_steps - 1e-9)))

    @property
    def area(self) -> float:
        """Arena area A = L^2 [m^2]."""
        return self.arena_side**2

    @property
    def d_max(self) -> float:
        """Largest separation in the arena, L * sqrt(2) [m]; with a map, the longest
        straight distance between points of free cells."""
        grid = self.occupancy
        return theory.diagonal(self.arena_side) if grid is None else grid.longest_free_distance()

    @functools.cached_property
    def occupancy(self):
        """The map's grid (:class:`kinetrack.maps.OccupancyMap`), None without obstacles."""
        return map_rules.scenario_map(self)

    @property
    def coverage(self) -> float:
        """Communication coverage Lambda = sum_i pi r_c,i^2 / A (dimensionless); for one
        homogeneous team N pi r_c^2 / A. With a map, A is the free area A_free."""
        if self.groups is None:
            value = float(theory.coverage(self.n_robots, self.comm_radius, self.arena_side))
        else:
            value = float(
                sum(theory.coverage(g.count, g.comm_radius, self.arena_side) for g in self.groups)
            )
        grid = self.occupancy
        return value if grid is None else value * self.area / grid.free_area

    @functools.cached_property
    def team_groups(self) -> tuple[RobotGroup, ...]:
        """The team as groups: the given ones, or one group ``"team"`` of the scenario's
        robots (a homogeneous team is one group)."""
        if self.groups is not None:
            return self.groups
        values = {name: getattr(self, name) for name in GROUP_FIELDS}
        return (RobotGroup(name="team", count=self.n_robots, **values),)

    @property
    def may_fail(self) -> bool:
        """Whether some robot may fail: some group's ``failure_rate`` is above 0."""
        return any(g.failure_rate > 0.0 for g in self.team_groups)

    @property
    def max_comm_radius(self) -> float:
        """Largest communication radius in the team [m]."""
        return max(g.comm_radius for g in self.team_groups)

    @property
    def meeting_point(self) -> tuple[float, float]:
        """Rendezvous point [m]: ``rendezvous_point`` or the arena centre (on a map, the
        free cell nearest it)."""
        if self.rendezvous_point is not None:
            return self.rendezvous_point
        return map_rules.default_meeting_point(self)

    @property
    def fresh_threshold(self) -> float:
        """tau_fresh [s], defaulting to r_s / v_t."""
        return (
            self.tau_fresh if self.tau_fresh is not None else self.sense_radius / self.target_speed
        )

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed."""
        return make_scenario({**self.model_dump(), **changes})


FIELD_NAMES: tuple[str, ...] = tuple(Scenario.model_fields)
NUMERIC_FIELDS = frozenset(
    name
    for name, info in Scenario.model_fields.items()
    if info.annotation in (int, float, float | None, int | None)
)
"""Fields that hold numbers (a boolean given for one is refused)."""
TRACK_SETTINGS: tuple[str, ...] = tuple(
    "comm_radius sense_radius robot_speed target_speed protocol prior uninformed_error "
    "estimator obs_noise steady_fraction tau_fresh bandwidth link_success".split()
)
"""Fields a replay of logged tracks may set (the others come from the data)."""
REPLAY_MAX_GAP = 2.0
"""Default longest pause [s] between two samples of a robot that still counts as present
in a replay (docs/model.md section 12)."""
PARAMETER_UNITS: dict[str, str] = {
    "n_robots": "robots",
    "arena_side": "m",
    "comm_radius": "m",
    "sense_radius": "m",
    "robot_speed": "m/s",
    "target_speed": "m/s",
    "dt": "s",
    "duration": "s",
    "turn_noise": "rad/sqrt(s)",
    "uninformed_error": "d_max",
    "obs_noise": "m",
    "steady_fraction": "1",
    "tau_fresh": "s",
    "n_targets": "targets",
    "bandwidth": "estimates/step",
    "link_success": "1",
    "failure_rate": "1/s",
    "map_seed": "seed",
    "map_resolution": "m",
}
"""Unit of every numeric scenario field ("1": dimensionless)."""
FILE_ONLY_FIELDS: tuple[str, ...] = ("groups", "rendezvous_point", "obstacles")
"""Fields that are lists or tables, given only in a config file."""
FLAG_FIELDS: tuple[str, ...] = tuple(name for name in FIELD_NAMES if name not in FILE_ONLY_FIELDS)
"""Fields that have a command-line flag (``--map-name``, ``--line-of-sight`` ...)."""
DESIGN_PARAMETERS = ("n_robots", "comm_radius", "arena_side", "sense_radius", "link_success")
"""Fields that ``design`` can size."""
DESIGN_MAX_RUNS = 3000
"""Runs one inverse design may spend by default (``design --max-runs``)."""


def _fill_groups(data: dict[str, Any]) -> dict[str, Any]:
    """Groups take the scenario's per-robot fields they omit; ``n_robots`` is their total
    (given as well, it must equal the total)."""
    groups = data["groups"]
    if not isinstance(groups, (list, tuple)) or not groups:
        raise ValueError(f"groups must be a non-empty list of tables (got {_show(groups)})")
    filled = []
    for index, group in enumerate(groups):
        if isinstance(group, RobotGroup):
            group = group.model_dump()
        if not isinstance(group, dict):
            raise ValueError(f"groups[{index}] must be a table (got {_show(group)})")
        unknown = [k for k in group if k not in RobotGroup.model_fields]
        if unknown:
            choices = tuple(RobotGroup.model_fields)
            raise ValueError(
                f"groups[{index}]: unknown field '{unknown[0]}'{_nearest(unknown[0], choices)}"
            )
        defaults = {
            name: data.get(name, Scenario.model_fields[name].default) for name in GROUP_FIELDS
        }
        try:
            filled.append(RobotGroup(**{**defaults, **group}).model_dump())
        except ValidationError as exc:
            choices = tuple(RobotGroup.model_fields)
            raise ValueError(
                describe_validation_error(exc, choices, where=f"groups[{index}].")
            ) from None
    total = sum(g["count"] for g in filled)
    given = data.get("n_robots")
    if given is not None and given != total:
        raise ValueError(
            f"n_robots must equal the groups' total count {total} or be left out "
            f"(got {_show(given)})"
        )
    return {**data, "groups": filled, "n_robots": total}


def make_scenario(
    values: dict[str, Any] | None = None, *, where: str = "", **kwargs: Any
) -> Scenario:
    """Build a :class:`Scenario`, raising one :class:`ConfigError` on bad input.

    Parameters
    ----------
    values, **kwargs
        Field values; unknown names are refused with the nearest valid name suggested.
    where
        Prefix for messages (for example ``"study.toml: base."``).

    Examples
    --------
    >>> from kinetrack import ConfigError, make_scenario
    >>> make_scenario(n_robots=20, comm_radius=15.0).comm_radius
    15.0
    >>> try:
    ...     make_scenario(comm_radus=5)
    ... except ConfigError as error:
    ...     print(error)
    unknown field 'comm_radus'; did you mean 'comm_radius'?
    """
    data = {**(values or {}), **kwargs}
    try:
        return Scenario(**data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, FIELD_NAMES, where)) from None


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Load a scenario from TOML, YAML or JSON; ``overrides`` win over the file.

    A file may hold the fields at top level or under a ``[scenario]`` table.

    Examples
    --------
    >>> from pathlib import Path
    >>> from kinetrack import load_scenario
    >>> _ = Path("team.toml").write_text("[scenario]\\nn_robots = 20\\narena_side = 150.0\\n")
    >>> load_scenario("team.toml", comm_radius=12.0).model_dump(
    ...     include={"n_robots", "arena_side", "comm_radius"})
    {'n_robots': 20, 'arena_side': 150.0, 'comm_radius': 12.0}
    """
    data = read_mapping(path)
    if set(data) == {"scenario"} and isinstance(data["scenario"], dict):
        data = data["scenario"]
    return make_scenario({**data, **overrides}, where=f"{Path(path).name}: ")
