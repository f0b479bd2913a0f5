"""Validated scenario model: every parameter of MODEL.md sections 1 to 4.

All user-facing parameters are validated once, here, at the edge. Inside the engine the
data are trusted. Every validation problem is reported as one :class:`ConfigError` whose
message has the form ``"comm_radius must be > 0 (got -1.0)"``.
"""

from __future__ import annotations

import difflib
import json
import math
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

RobotMotion = Literal["crw", "lawnmower"]
TargetMotion = Literal["crw", "billiard", "waypoint"]
Protocol = Literal["pairwise", "flood", "none", "oracle"]
Prior = Literal["uninformed", "briefed", "uniform"]
Estimator = Literal["last", "constant_velocity"]

PROTOCOLS: tuple[str, ...] = ("pairwise", "flood", "none", "oracle")


class ConfigError(ValueError):
    """A user-supplied parameter is invalid; the message names field, range and value."""


class Scenario(BaseModel):
    """One simulated world: team, arena, motion, sensing, exchange and measurement.

    Defaults are the paper's base condition (MODEL.md section 7). Lengths in metres,
    speeds in m/s, times in seconds, angles in radians.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    n_robots: int = Field(40, ge=1, description="team size N")
    arena_side: float = Field(100.0, gt=0, description="side L of the square arena [m]")
    comm_radius: float = Field(10.0, gt=0, description="communication radius r_c [m]")
    sense_radius: float = Field(5.0, gt=0, description="sensing radius r_s [m]")
    robot_speed: float = Field(2.0, gt=0, description="robot speed v_r [m/s]")
    target_speed: float = Field(2.0, gt=0, description="target speed v_t [m/s]")
    dt: float = Field(0.1, gt=0, description="time step [s]")
    duration: float = Field(200.0, gt=0, description="run length [s], a whole number of steps")
    turn_noise: float = Field(0.5, ge=0, description="CRW heading noise [rad/sqrt(s)]")
    robot_motion: RobotMotion = Field("crw", description="robot motion model")
    target_motion: TargetMotion = Field("crw", description="target motion model")
    protocol: Protocol = Field("pairwise", description="exchange protocol")
    prior: Prior = Field("uninformed", description="robots' knowledge at t = 0")
    uninformed_error: float = Field(
        1.0, ge=0, description="error charged to a robot with no estimate [d_max]"
    )
    estimator: Estimator = Field("last", description="how a held estimate is used")
    obs_noise: float = Field(0.0, ge=0, description="std of sensing noise per axis [m]")
    steady_fraction: float = Field(
        0.5, gt=0, le=1, description="trailing fraction of steps in the metric window"
    )
    tau_fresh: float | None = Field(
        None, gt=0, description="freshness threshold [s]; default r_s / v_t"
    )

    @model_validator(mode="after")
    def _check_consistency(self) -> Scenario:
        steps = self.duration / self.dt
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
        return self

    # ---- derived quantities (MODEL.md sections 1, 4) -----------------------------------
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
        """Largest separation in the arena, L * sqrt(2) [m]."""
        return self.arena_side * math.sqrt(2.0)

    @property
    def coverage(self) -> float:
        """Communication coverage Lambda = N pi r_c^2 / A (dimensionless)."""
        return self.n_robots * math.pi * self.comm_radius**2 / self.area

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


def require_count(name: str, value: int | None, minimum: int = 1) -> None:
    """Refuse a count below ``minimum`` (None means "use the default")."""
    if value is not None and value < minimum:
        raise ConfigError(f"{name} must be >= {minimum} (got {value})")


def _nearest(name: str, choices: list[str] | tuple[str, ...]) -> str:
    close = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def describe_validation_error(
    exc: ValidationError, choices: tuple[str, ...] | list[str], where: str = ""
) -> str:
    """Turn pydantic's first error into one line: field, allowed range, value given."""
    err = exc.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in err.get("loc", ()) if not isinstance(p, int))
    name = f"{where}{loc}" if loc else where.rstrip(".")
    kind = err["type"]
    ctx = err.get("ctx") or {}
    got = err.get("input")
    ops = {
        "greater_than": ">",
        "greater_than_equal": ">=",
        "less_than": "<",
        "less_than_equal": "<=",
    }
    shown = _show(got)
    if kind == "extra_forbidden":
        return f"{where}unknown field '{loc}'{_nearest(loc.split('.')[-1], choices)}"
    if kind in ops:
        bound = next(iter(ctx.values()))
        return f"{name} must be {ops[kind]} {bound:g} (got {shown})"
    if kind == "literal_error":
        allowed = ctx.get("expected", "")
        options = _literal_options(allowed)
        return f"{name} must be one of {allowed} (got {shown}){_nearest(got, options)}"
    if kind == "value_error":
        msg = str(ctx.get("error", err["msg"]))
        return f"{where}{msg}" if where else msg
    if kind in ("int_parsing", "int_from_float", "int_type"):
        return f"{name} must be a whole number (got {shown})"
    if kind in ("float_parsing", "float_type", "finite_number"):
        return f"{name} must be a finite number (got {shown})"
    return f"{name}: {err['msg']} (got {shown})"


def _show(value: Any) -> str:
    """A given value as the user typed it: numbers bare, other text quoted."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return repr(value)
        return value
    return repr(value)


def _literal_options(expected: str) -> list[str]:
    return [part.strip(" '\"") for part in expected.replace(" or ", ",").split(",") if part.strip()]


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
    """
    data = {**(values or {}), **kwargs}
    for key, value in data.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{where}{key} must be a finite number (got {value!r})")
    try:
        return Scenario(**data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, FIELD_NAMES, where)) from None


def read_mapping(path: str | Path) -> dict[str, Any]:
    """Read a TOML, YAML or JSON file into a dict, with one clear error on failure."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    text = path.read_text()
    try:
        if suffix == ".toml":
            import tomllib

            data = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise ConfigError(
                f"{path.name}: file type must be one of .toml, .yaml, .yml, .json (got {suffix!r})"
            )
    except ConfigError:
        raise
    except Exception as exc:  # parser errors differ by format; report them alike
        raise ConfigError(
            f"{path.name}: cannot parse {suffix[1:].upper()}: {exc}".replace("\n", " ")
        ) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"{path.name}: must hold a table of scenario fields (got {type(data).__name__})"
        )
    return data


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Load a scenario from TOML, YAML or JSON; ``overrides`` win over the file.

    A file may hold the fields at top level or under a ``[scenario]`` table.
    """
    data = read_mapping(path)
    if set(data) == {"scenario"} and isinstance(data["scenario"], dict):
        data = data["scenario"]
    return make_scenario({**data, **overrides}, where=f"{Path(path).name}: ")
