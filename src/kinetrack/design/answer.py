"""The outcome of an inverse design, and how a design's field is set (for a team of
groups, that of the group being sized)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from kinetrack.config import Scenario

CONFIDENCE = 0.90

GROUP_FIELDS_VARIED = {
    "n_robots": "count",
    "comm_radius": "comm_radius",
    "sense_radius": "sense_radius",
}


def with_value(scenario: Scenario, vary: str, value: float) -> Scenario:
    """The design with ``vary`` set to ``value``. For a team of groups, ``n_robots``,
    ``comm_radius`` and ``sense_radius`` are those of the last group (the one being sized,
    e.g. the relays), and the team's total follows."""
    if scenario.groups is None or vary not in GROUP_FIELDS_VARIED:
        return scenario.replace(**{vary: value})
    groups = [g.model_dump() for g in scenario.groups]
    groups[-1][GROUP_FIELDS_VARIED[vary]] = value
    return scenario.replace(groups=groups, n_robots=sum(g["count"] for g in groups))


@dataclass
class DesignResult:
    """Outcome of an inverse design search for one parameter.

    ``confirmed_value`` is the answer: the smallest value (largest for ``arena_side``) at
    which the monotone fit of the simulated error (its mean, or its ``quantile`` over
    runs) is at most the target, rounded up to a whole robot for ``n_robots``;
    ``interval`` its ``confidence`` bootstrap interval (docs/model.md section 12).
    ``simulated_error`` and ``simulated_error_se`` are the runs' statistic at the answer
    and its standard error (bootstrap, over ``answer_runs`` runs); ``simulations`` lists
    every value tried with its runs, mean, standard error, quantile and fitted value;
    ``runs`` counts every run spent; ``spread`` holds run-error quantiles at the answer
    and ``never_saw`` the runs there in which no robot ever sensed the target.
    ``below`` and ``above`` are the tried values either side of the answer.
    """

    parameter: str
    target_error: float
    allowed_range: tuple[float, float]
    surrogate_value: float | None
    surrogate_error: float | None
    confirmed_value: float | None
    simulated_error: float | None
    simulated_error_se: float | None
    simulations: list[dict[str, float]]
    message: str
    confidence: float = CONFIDENCE
    upper_bound: float | None = None
    below: dict[str, float] | None = None
    above: dict[str, float] | None = None
    interval: tuple[float, float] | None = None
    runs: int = 0
    answer_runs: int = 0
    quantile: float | None = None
    spread: dict[str, float] | None = None
    never_saw: int = 0
    decided: bool = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _value(parameter: str, value: float) -> float:
    return int(round(value)) if parameter == "n_robots" else float(value)
