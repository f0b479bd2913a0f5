"""Study definitions as data: a base scenario, conditions, protocols, replicates, a seed.

A study file (TOML or YAML) looks like::

    name = "factorial"
    description = "..."
    seed = 2026
    replicates = 10
    protocols = ["pairwise"]          # run side by side on the same draws

    [base]                            # scenario fields shared by every condition
    robot_speed = 2.0

    [grid]                            # full factorial over these levels
    n_robots = [10, 20, 40, 80]

    [[conditions]]                    # explicit conditions, each a table of fields
    n_robots = 5

    [sweeps]                          # one at a time around the base
    comm_radius = [5, 10, 20]

Conditions are numbered in that order: grid (last field fastest), then the explicit list,
then each sweep's values in file order. Condition ``i`` and replicate ``r`` draw from
``SeedSequence(seed, spawn_key=(i, r))`` for every protocol, so protocols are compared on
identical trajectories.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from kinetrack.config import (
    FIELD_NAMES,
    PROTOCOLS,
    ConfigError,
    Scenario,
    _nearest,
    describe_validation_error,
    make_scenario,
    read_mapping,
)

STUDY_FIELDS = (
    "name",
    "description",
    "seed",
    "replicates",
    "protocols",
    "base",
    "grid",
    "conditions",
    "sweeps",
)


@dataclass(frozen=True)
class Condition:
    """One condition of a study: its index, group label and full scenario."""

    index: int
    group: str
    scenario: Scenario


class Study(BaseModel):
    """A validated study definition (see the module docstring for the file format)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("custom", min_length=1)
    description: str = ""
    seed: int = Field(2026, ge=0)
    replicates: int = Field(10, ge=1)
    protocols: tuple[str, ...] = ("pairwise",)
    base: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    conditions: list[dict[str, Any]] = Field(default_factory=list)
    sweeps: dict[str, list[Any]] = Field(default_factory=dict)

    @field_validator("protocols")
    @classmethod
    def _known_protocols(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            raise ValueError("protocols must list at least one protocol (got [])")
        for name in value:
            if name not in PROTOCOLS:
                allowed = ", ".join(repr(p) for p in PROTOCOLS)
                raise ValueError(
                    f"protocols must be among {allowed} (got {name!r}){_nearest(name, PROTOCOLS)}"
                )
        if len(set(value)) != len(value):
            raise ValueError(f"protocols must not repeat (got {list(value)})")
        return value

    # ---- expansion ---------------------------------------------------------------------
    def condition_overrides(self) -> list[tuple[str, dict[str, Any]]]:
        """``(group, fields)`` of every condition, in index order."""
        out: list[tuple[str, dict[str, Any]]] = []
        if self.grid:
            names = list(self.grid)
            for combo in itertools.product(*self.grid.values()):
                out.append(("grid", dict(zip(names, combo, strict=True))))
        out += [("list", dict(item)) for item in self.conditions]
        for name, values in self.sweeps.items():
            out += [(f"sweep:{name}", {name: value}) for value in values]
        if not out:
            out.append(("base", {}))
        return out

    def expand(self, where: str = "") -> list[Condition]:
        """Every condition as a validated scenario (protocol set per run)."""
        where = where or f"study {self.name!r}: "
        conditions = []
        for index, (group, fields) in enumerate(self.condition_overrides()):
            label = group if group in ("base", "grid", "list") else group.replace(":", ".")
            scenario = make_scenario({**self.base, **fields}, where=f"{where}{label}: ")
            conditions.append(Condition(index, group, scenario))
        return conditions

    @property
    def n_runs(self) -> int:
        """Total runs: conditions x protocols x replicates."""
        return len(self.condition_overrides()) * len(self.protocols) * self.replicates

    def canonical(self) -> dict[str, Any]:
        """The definition as plain data (what is saved beside the results)."""
        return json.loads(self.model_dump_json())

    def fingerprint(self) -> str:
        """Short hash of the definition: two studies with equal fingerprints are equal."""
        text = json.dumps(self.canonical(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_replicates(self, replicates: int | None) -> Study:
        """A copy with another replicate count (None keeps this one)."""
        if replicates is None:
            return self
        return make_study({**self.canonical(), "replicates": replicates}, where="--replicates: ")


def _check_scenario_keys(data: dict[str, Any], where: str) -> None:
    tables = [("base", data.get("base", {}))]
    tables += [("grid", data.get("grid", {})), ("sweeps", data.get("sweeps", {}))]
    tables += [(f"conditions[{i}]", c) for i, c in enumerate(data.get("conditions", []) or [])]
    for table, mapping in tables:
        if not isinstance(mapping, dict):
            raise ConfigError(f"{where}{table} must be a table of scenario fields")
        for key, value in mapping.items():
            if key not in FIELD_NAMES:
                raise ConfigError(
                    f"{where}{table}: unknown scenario field '{key}'{_nearest(key, FIELD_NAMES)}"
                )
            if table in ("grid", "sweeps") and (not isinstance(value, list) or not value):
                raise ConfigError(
                    f"{where}{table}.{key} must be a non-empty list of values (got {value!r})"
                )


def make_study(data: dict[str, Any], where: str = "") -> Study:
    """Validate a study mapping, raising one :class:`ConfigError` naming key and range."""
    for key in data:
        if key not in STUDY_FIELDS:
            raise ConfigError(f"{where}unknown study key '{key}'{_nearest(key, STUDY_FIELDS)}")
    _check_scenario_keys(data, where)
    try:
        study = Study(**data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, STUDY_FIELDS, where)) from None
    study.expand(where=where)  # every condition must be a valid scenario
    return study


def load_study(path: str | Path) -> Study:
    """Load and validate a study file (TOML, YAML or JSON)."""
    path = Path(path)
    return make_study(read_mapping(path), where=f"{path.name}: ")
