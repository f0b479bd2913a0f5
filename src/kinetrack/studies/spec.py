"""Study definitions as data: a base scenario, conditions, protocols, replicates, a seed.

A study file (TOML or YAML) looks like::

    name = "factorial"
    description = "..."
    seed = 2026
    replicates = 10
    protocols = ["pairwise"]          # run side by side on the same draws
    contacts = false                  # true: store every run's contact log too
    common_seeds = ["robot_motion"]   # conditions differing only here share their draws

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
identical trajectories. With ``common_seeds``, conditions that differ only in the listed
fields draw from the seed key of the first of them (``seed_condition``), so that, for
instance, ``crw`` and ``rendezvous`` teams start from the same positions and headings.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError, field_validator

from kinetrack.config import (
    FIELD_NAMES,
    PROTOCOLS,
    SEED_LIMIT,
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
    "contacts",
    "common_seeds",
)


@dataclass(frozen=True)
class Condition:
    """One condition of a study: its index, group label, full scenario and the condition
    index its draws come from (``seed_condition``; itself unless ``common_seeds`` says)."""

    index: int
    group: str
    scenario: Scenario
    seed_condition: int = -1

    def __post_init__(self) -> None:
        if self.seed_condition < 0:
            object.__setattr__(self, "seed_condition", self.index)


FULL_CHECK_LIMIT = 20_000
"""Studies with at most this many conditions have every condition validated when loaded;
larger grids are checked on every level and every corner (see :meth:`Study.validate`)."""


class Study(BaseModel):
    """A validated study definition (see the module docstring for the file format).

    Conditions are expanded lazily (:meth:`iter_conditions`), so a grid of millions of
    conditions costs memory only for the ones being run.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("custom", min_length=1)
    description: str = ""
    seed: int = Field(2026, ge=0, lt=SEED_LIMIT)
    replicates: int = Field(10, ge=1)
    protocols: tuple[str, ...] = ("pairwise",)
    base: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    conditions: list[dict[str, Any]] = Field(default_factory=list)
    sweeps: dict[str, list[Any]] = Field(default_factory=dict)
    contacts: StrictBool = False
    common_seeds: tuple[str, ...] = ()

    @field_validator("seed", "replicates", mode="before")
    @classmethod
    def _whole_numbers(cls, value: Any, info) -> Any:
        if isinstance(value, bool):
            raise ValueError(f"{info.field_name} must be a whole number, not a boolean")
        return value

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

    @field_validator("common_seeds")
    @classmethod
    def _known_fields(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        for name in value:
            if name not in FIELD_NAMES:
                raise ValueError(
                    f"common_seeds must list scenario fields (got {name!r})"
                    f"{_nearest(name, FIELD_NAMES)}"
                )
        return value

    # ---- expansion ---------------------------------------------------------------------
    def iter_overrides(self) -> Iterator[tuple[str, dict[str, Any]]]:
        """``(group, fields)`` of every condition, in index order, one at a time."""
        if self.grid:
            names = list(self.grid)
            for combo in itertools.product(*self.grid.values()):
                yield "grid", dict(zip(names, combo, strict=True))
        yield from self._listed_overrides()
        if not (self.grid or self.conditions or self.sweeps):
            yield "base", {}

    def _listed_overrides(self) -> Iterator[tuple[str, dict[str, Any]]]:
        """The explicit conditions, then the sweeps (a file's worth, never huge)."""
        for item in self.conditions:
            yield "list", dict(item)
        for name, values in self.sweeps.items():
            for value in values:
                yield f"sweep:{name}", {name: value}

    def condition_overrides(self) -> list[tuple[str, dict[str, Any]]]:
        """``(group, fields)`` of every condition, in index order (a list: small studies)."""
        return list(self.iter_overrides())

    @property
    def n_conditions(self) -> int:
        """Number of conditions, counted without expanding them."""
        grid = math.prod(len(v) for v in self.grid.values()) if self.grid else 0
        count = grid + len(self.conditions) + sum(len(v) for v in self.sweeps.values())
        return max(count, 1)

    @property
    def varied_fields(self) -> list[str]:
        """Scenario fields that differ between conditions, sorted."""
        keys = set(self.grid) | set(self.sweeps)
        keys |= {k for item in self.conditions for k in item}
        return sorted(keys)

    def _condition(self, index: int, group: str, fields: dict[str, Any], where: str) -> Condition:
        label = group if group in ("base", "grid", "list") else group.replace(":", ".")
        scenario = make_scenario({**self.base, **fields}, where=f"{where}{label}: ")
        return Condition(index, group, scenario)

    def iter_conditions(self, where: str = "") -> Iterator[Condition]:
        """Every condition as a validated scenario (protocol set per run), lazily."""
        where = where or f"study {self.name!r}: "
        first: dict[str, int] = {}
        for index, (group, fields) in enumerate(self.iter_overrides()):
            condition = self._condition(index, group, fields, where)
            if self.common_seeds:
                rest = {k: v for k, v in fields.items() if k not in self.common_seeds}
                key = json.dumps(rest, sort_keys=True, default=str)
                seed_condition = first.setdefault(key, index)
                condition = Condition(index, group, condition.scenario, seed_condition)
            yield condition

    def expand(self, where: str = "") -> list[Condition]:
        """Every condition as a validated scenario, as a list (small studies)."""
        return list(self.iter_conditions(where))

    def _corner_conditions(self, where: str) -> Iterator[Condition]:
        """The grid's corners (each numeric level at its minimum and maximum, every other
        level as given) joined with the explicit conditions and sweeps."""
        levels = []
        for values in self.grid.values():
            numbers = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
            others = [v for v in values if v not in numbers]
            corners = [min(numbers), max(numbers)] if numbers else []
            levels.append(others + [v for i, v in enumerate(corners) if v not in corners[:i]])
        names = list(self.grid)
        for combo in itertools.product(*levels):
            yield self._condition(0, "grid", dict(zip(names, combo, strict=True)), where)
        overrides = self._listed_overrides()
        for group, fields in overrides:
            yield self._condition(0, group, fields, where)

    def check_conditions(self, where: str = "") -> list[Condition]:
        """Validate the conditions and return those that bound the study's cost.

        Up to :data:`FULL_CHECK_LIMIT` conditions, every one is built. A larger grid is
        checked on each level against the base, on every pair of ``duration`` and ``dt``
        levels (whole steps), and on every corner: the scenario's other constraints
        (``v dt < L``, coverage > 0) and the run's cost are monotone in each field, so the
        corners bound them. Returns the conditions checked.
        """
        where = where or f"study {self.name!r}: "
        if self.n_conditions <= FULL_CHECK_LIMIT:
            return self.expand(where)
        for name, values in self.grid.items():
            for value in values:
                self._condition(0, f"sweep:{name}", {name: value}, where)
        steps_levels = [self.grid.get("duration", [None]), self.grid.get("dt", [None])]
        for duration, step in itertools.product(*steps_levels):
            fields = {k: v for k, v in (("duration", duration), ("dt", step)) if v is not None}
            self._condition(0, "grid", fields, where)
        return list(self._corner_conditions(where))

    @property
    def n_runs(self) -> int:
        """Total runs: conditions x protocols x replicates."""
        return self.n_conditions * len(self.protocols) * self.replicates

    def robot_steps(self) -> int:
        """Robot-steps of one replicate of one protocol over every condition (for cost
        estimates); computed from the grid's levels without expanding a large grid."""
        if self.n_conditions <= FULL_CHECK_LIMIT:
            return sum(c.scenario.n_robots * c.scenario.n_steps for c in self.iter_conditions())
        defaults = Scenario.model_fields
        sizing = ("n_robots", "duration", "dt")
        axes = [self.grid.get(k, [self.base.get(k, defaults[k].default)]) for k in sizing]
        others = math.prod(len(v) for k, v in self.grid.items() if k not in sizing)
        total = 0
        for n, duration, step in itertools.product(*axes):
            total += int(n) * int(round(float(duration) / float(step))) * others
        rest = self._listed_overrides()
        for index, (group, fields) in enumerate(rest):
            scenario = self._condition(index, group, fields, "").scenario
            total += scenario.n_robots * scenario.n_steps
        return total

    def canonical(self) -> dict[str, Any]:
        """The definition as plain data (what is saved beside the results); ``contacts``
        and ``common_seeds`` only when given, so that studies saved before they existed
        keep their fingerprint."""
        data = json.loads(self.model_dump_json())
        if not data["contacts"]:
            del data["contacts"]
        if not data["common_seeds"]:
            del data["common_seeds"]
        return data

    def fingerprint(self) -> str:
        """Short hash of the definition: two studies with equal fingerprints run the same
        runs. The description is words, not design: editing it keeps a store resumable."""
        design = {k: v for k, v in self.canonical().items() if k != "description"}
        text = json.dumps(design, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def map_files(self) -> list[str]:
        """The ``map_file`` values the study's conditions name (base, grid, sweeps and
        conditions), in order, each once."""
        found = [self.base.get("map_file")]
        found += [*self.grid.get("map_file", []), *self.sweeps.get("map_file", [])]
        found += [condition.get("map_file") for condition in self.conditions]
        return list(dict.fromkeys(str(f) for f in found if f is not None))

    def with_replicates(self, replicates: int | None) -> Study:
        """A copy with another replicate count (None keeps this one)."""
        if replicates is None:
            return self
        return make_study({**self.canonical(), "replicates": replicates}, where="replicates: ")


def _check_scenario_keys(data: dict[str, Any], where: str) -> None:
    for key in ("base", "grid", "sweeps"):
        if not isinstance(data.get(key, {}), dict):
            raise ConfigError(
                f"{where}{key} must be a table of scenario fields (got {data[key]!r})"
            )
    conditions = data.get("conditions", []) or []
    if not isinstance(conditions, list):
        raise ConfigError(
            f"{where}conditions must be a list of tables of scenario fields (got {conditions!r})"
        )
    tables = [("base", data.get("base", {}))]
    tables += [("grid", data.get("grid", {})), ("sweeps", data.get("sweeps", {}))]
    tables += [(f"conditions[{i}]", c) for i, c in enumerate(conditions)]
    for table, mapping in tables:
        if not isinstance(mapping, dict):
            raise ConfigError(
                f"{where}{table} must be a table of scenario fields (got {mapping!r})"
            )
        for key, value in mapping.items():
            if key == "protocol":
                raise ConfigError(
                    f"{where}{table}: protocol is set by the study's protocols list "
                    f"(got protocol in {table}); list it there, e.g. protocols = [{value!r}]"
                    if not isinstance(value, list)
                    else f"{where}{table}: protocol is set by the study's protocols list; "
                    f"use protocols = {value!r}"
                )
            if key not in FIELD_NAMES:
                raise ConfigError(
                    f"{where}{table}: unknown scenario field '{key}'{_nearest(key, FIELD_NAMES)}"
                )
            if table in ("grid", "sweeps") and (not isinstance(value, list) or not value):
                raise ConfigError(
                    f"{where}{table}.{key} must be a non-empty list of values (got {value!r})"
                )
            if table in ("grid", "sweeps") and any(v in value[:k] for k, v in enumerate(value)):
                raise ConfigError(  # a repeated level is the same condition run twice
                    f"{where}{table}.{key} must not repeat a value (got {value!r})"
                )
    for index, condition in enumerate(conditions):
        if condition in conditions[:index]:  # as a repeated level: one condition run twice
            raise ConfigError(
                f"{where}conditions[{index}] must not repeat conditions"
                f"[{conditions.index(condition)}] (got {condition!r})"
            )


def make_study(data: dict[str, Any], where: str = "") -> Study:
    """Validate a study mapping, raising one :class:`ConfigError` naming key and range.

    The keys are those of a study file: ``name``, ``seed``, ``replicates``,
    ``protocols``, ``base``, ``grid``, ``conditions``, ``sweeps`` and the options of
    docs/model.md section 10.

    Examples
    --------
    >>> from kinetrack.studies import make_study
    >>> study = make_study({"name": "radios", "replicates": 5,
    ...                     "grid": {"comm_radius": [5.0, 10.0, 20.0]}})
    >>> study.n_runs  # 3 conditions x 1 protocol x 5 replicates
    15
    >>> try:
    ...     make_study({"name": "x", "replicate": 5})
    ... except ValueError as error:
    ...     print(error)
    unknown study key 'replicate'; did you mean 'replicates'?
    """
    for key in data:
        if key not in STUDY_FIELDS:
            raise ConfigError(f"{where}unknown study key '{key}'{_nearest(key, STUDY_FIELDS)}")
    _check_scenario_keys(data, where)
    try:
        study = Study(**data)
    except ValidationError as exc:
        raise ConfigError(describe_validation_error(exc, STUDY_FIELDS, where)) from None
    study.check_conditions(where=where)  # every condition must be a valid scenario
    return study


def load_study(path: str | Path) -> Study:
    """Load and validate a study file (TOML, YAML or JSON).

    Examples
    --------
    >>> from pathlib import Path
    >>> from kinetrack.studies import load_study
    >>> _ = Path("speeds.toml").write_text(
    ...     'name = "speeds"\\nreplicates = 4\\n[sweeps]\\ntarget_speed = [1.0, 2.0, 4.0]\\n')
    >>> load_study("speeds.toml").n_runs
    12
    """
    path = Path(path)
    return make_study(read_mapping(path, "study file"), where=f"{path.name}: ")
