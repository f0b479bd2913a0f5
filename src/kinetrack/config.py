"""Validated scenario model: every parameter of docs/model.md sections 1 to 6.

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

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from kinetrack import theory

# The option families: each name's position is its integer code in the kernels.
PROTOCOLS: tuple[str, ...] = ("pairwise", "flood", "none", "oracle")
ROBOT_MOTIONS: tuple[str, ...] = ("crw", "lawnmower")
TARGET_MOTIONS: tuple[str, ...] = ("crw", "billiard", "waypoint")
PRIORS: tuple[str, ...] = ("uninformed", "briefed", "uniform")
ESTIMATORS: tuple[str, ...] = ("last", "constant_velocity")

RobotMotion = Literal[ROBOT_MOTIONS]
TargetMotion = Literal[TARGET_MOTIONS]
Protocol = Literal[PROTOCOLS]
Prior = Literal[PRIORS]
Estimator = Literal[ESTIMATORS]


SEED_LIMIT = 2**63
"""Seeds are integers in ``[0, 2**63)``: what numpy's SeedSequence and Parquet's int64
columns both hold."""

LENGTH_LIMIT = 1e9
"""Largest length [m] or speed [m/s] a scenario accepts: keeps areas and distances finite
and positions resolvable in float64."""


class ConfigError(ValueError):
    """A user-supplied parameter is invalid; the message names field, range and value.

    ``param`` names the argument the message starts with (for example ``"directory"``),
    so that a command line can say which flag it was (``--out``).
    """

    def __init__(self, message: str, param: str | None = None) -> None:
        super().__init__(message)
        self.param = param


def check_seed(seed: object, name: str = "seed") -> int:
    """Refuse a seed that is not a whole number in ``[0, 2**63)``; return it as int."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"{name} must be a whole number in [0, 2**63) (got {seed!r})")
    if not 0 <= int(seed) < SEED_LIMIT:
        raise ConfigError(f"{name} must be >= 0 and < 2**63 (got {seed})")
    return int(seed)


class Scenario(BaseModel):
    """One simulated world: team, arena, motion, sensing, exchange and measurement.

    Defaults are the paper's base condition (docs/model.md section 10). Lengths in metres,
    speeds in m/s, times in seconds, angles in radians.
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

    @model_validator(mode="before")
    @classmethod
    def _no_booleans(cls, data: Any) -> Any:
        # pydantic reads true as 1 for numbers; a boolean is never a count or a length.
        if isinstance(data, dict):
            for key, value in data.items():
                if isinstance(value, (bool, np.bool_)) and key in NUMERIC_FIELDS:
                    raise ValueError(f"{key} must be a number, not a boolean (got {value})")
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
        """Largest separation in the arena, L * sqrt(2) [m]."""
        return theory.diagonal(self.arena_side)

    @property
    def coverage(self) -> float:
        """Communication coverage Lambda = N pi r_c^2 / A (dimensionless)."""
        return float(theory.coverage(self.n_robots, self.comm_radius, self.arena_side))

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
    if info.annotation in (int, float, float | None)
)
"""Fields that hold numbers (a boolean given for one is refused)."""
TRACK_SETTINGS: tuple[str, ...] = (
    "comm_radius",
    "sense_radius",
    "robot_speed",
    "target_speed",
    "protocol",
    "prior",
    "uninformed_error",
    "estimator",
    "obs_noise",
    "steady_fraction",
    "tau_fresh",
)
"""Fields a replay of logged tracks may set (the others come from the data)."""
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
}
"""Unit of every numeric scenario field ("1": dimensionless)."""


def require_count(name: str, value: int | None, minimum: int = 1) -> None:
    """Refuse a count below ``minimum`` (None means "use the default")."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"{name} must be a whole number >= {minimum} (got {value!r})")
    if value < minimum:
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
        return f"{name} must be one of {allowed} (got {shown}){_nearest(str(got)[:100], options)}"
    if kind == "value_error":
        msg = str(ctx.get("error", err["msg"]))
        return f"{where}{msg}" if where else msg
    if kind in ("int_parsing", "int_from_float", "int_type", "int_parsing_size"):
        return f"{name} must be a whole number (got {shown})"
    if kind in ("tuple_type", "list_type"):
        return f"{name} must be a list (got {shown})"
    if kind in ("string_type", "string_too_short"):
        return f"{name} must be non-empty text (got {shown})"
    if kind in ("dict_type", "model_type"):
        return f"{name} must be a table (got {shown})"
    if kind in ("float_parsing", "float_type", "finite_number"):
        return f"{name} must be a finite number (got {shown})"
    return f"{name}: {err['msg']} (got {shown})"


SHOWN_CHARACTERS = 60


def _show(value: Any) -> str:
    """A given value as the user typed it (numbers bare, other text quoted), cut to
    ``SHOWN_CHARACTERS`` so that a message stays one readable line."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            text = repr(value)
        else:
            text = value
    else:
        text = repr(value)
    if len(text) > SHOWN_CHARACTERS:
        text = f"{text[: SHOWN_CHARACTERS - 10]}... ({len(text)} characters)"
    return text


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
    try:
        return Scenario(**data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, FIELD_NAMES, where)) from None


def read_text_file(path: Path, what: str) -> str:
    """The UTF-8 text of ``path``, or one :class:`ConfigError` saying why it cannot be read."""
    if not path.exists():
        raise ConfigError(f"{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r} is not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}); "
            "give a TOML, YAML or JSON file"
        ) from None


def read_mapping(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """Read a TOML, YAML or JSON file into a dict, with one clear error on failure."""
    path = Path(path)
    suffix = path.suffix.lower()
    text = read_text_file(path, what)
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
        raise ConfigError(f"{path.name}: must hold a table of fields (got {type(data).__name__})")
    return data


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Load a scenario from TOML, YAML or JSON; ``overrides`` win over the file.

    A file may hold the fields at top level or under a ``[scenario]`` table.
    """
    data = read_mapping(path)
    if set(data) == {"scenario"} and isinstance(data["scenario"], dict):
        data = data["scenario"]
    return make_scenario({**data, **overrides}, where=f"{Path(path).name}: ")
