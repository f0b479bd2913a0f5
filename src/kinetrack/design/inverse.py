"""Inverse design by simulation: the smallest team (or radio, or sensing radius), or the
largest arena, that reaches a target error with stated confidence.

The surrogate brackets the answer; simulations on common seeds decide it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from kinetrack.config import DESIGN_PARAMETERS, ConfigError, Scenario
from kinetrack.design.diagnose import simulate_mean
from kinetrack.design.surrogate import Surrogate

CONFIDENCE = 0.90
Z_ONE_SIDED = 1.2815515655446004  # the standard normal's 90% quantile
RELATIVE_TOLERANCE = 0.02  # bisection stops when a length bracket is this narrow
MAX_SIMULATIONS = 40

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

    ``confirmed_value`` is the smallest value (largest for ``arena_side``) whose simulated
    error meets the target with ``confidence`` (its one-sided upper bound is at most the
    target); ``below`` and ``above`` are the simulations either side of it (the last value
    that misses, and the next value past it). ``simulations`` lists every value tried.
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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _allowed(scenario: Scenario, parameter: str) -> tuple[float, float, int]:
    """(low, high, direction): direction +1 when a larger value lowers error."""
    side = scenario.arena_side
    if parameter == "link_success":
        return 0.001, 1.0, 1
    if parameter == "n_robots":
        return 1, 2000, 1
    if parameter == "comm_radius":
        return side / 1000.0, scenario.d_max, 1
    if parameter == "sense_radius":
        return side / 1000.0, side / 2.0, 1
    step = max(scenario.robot_speed, scenario.target_speed) * scenario.dt
    return max(scenario.comm_radius, 2.0 * step), 20.0 * side, -1


def _value(parameter: str, value: float) -> float:
    return int(round(value)) if parameter == "n_robots" else float(value)


def design(
    scenario: Scenario,
    target_error: float,
    vary: str,
    *,
    replicates: int = 10,
    seed: int = 2026,
    surrogate: Surrogate | None = None,
) -> DesignResult:
    """Smallest ``vary`` (largest for ``arena_side``) whose simulated error reaches
    ``target_error`` with 90% confidence.

    The surrogate only brackets the answer: its first value on a fine grid that meets the
    target. Simulation on common seeds (every value uses the same ``seed`` and replicate
    keys) then widens the bracket until one end misses and the other meets the target,
    and bisects it: to one robot for ``n_robots``, to 2% for lengths and link success.
    For a team of groups, see :func:`with_value`. A value "meets" when
    the upper one-sided 90% bound of its mean error, ``mean + 1.2816 SE``, is at most the
    target. Error is taken to fall monotonically in the helpful direction.

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> from kinetrack.design.inverse import design
    >>> result = design(make_scenario(duration=50.0), target_error=0.5, vary="n_robots",
    ...                 replicates=3)
    >>> result.parameter, result.upper_bound <= 0.5 < result.below["upper"]
    ('n_robots', True)
    """
    if vary not in DESIGN_PARAMETERS:
        raise ConfigError(f"vary must be one of {', '.join(DESIGN_PARAMETERS)} (got {vary!r})")
    if not 0 < target_error < 1:
        raise ConfigError(f"target_error must be > 0 and < 1 (got {target_error})")
    if replicates < 2:
        raise ConfigError(f"replicates must be >= 2 for a confidence bound (got {replicates})")
    surrogate = surrogate or Surrogate.load()
    low, high, direction = _allowed(scenario, vary)
    found, found_error = _surrogate_bracket(scenario, surrogate, target_error, vary, low, high)
    search = _Search(scenario, vary, replicates, seed, target_error, low, high, direction)
    answer = search.run(found)
    which = "smallest" if direction > 0 else "largest"
    below = above = None
    if answer is None:
        chosen = search.best()
        message = (
            f"no {vary} in [{low:g}, {high:g}] reaches error <= {target_error:g} with "
            f"{CONFIDENCE:.0%} confidence: the best value tried, {chosen['value']:g}, "
            f"simulates to {chosen['error']:.4f} +- {chosen['error_se']:.4f}"
        )
        if found is not None:
            message = (
                f"the surrogate suggests {vary} = {found:g}, but simulation does not reach it; "
                + message
            )
    else:
        chosen = search.results[answer]
        below, above = search.neighbours(answer)
        message = (
            f"{which} {vary} reaching error <= {target_error:g} with {CONFIDENCE:.0%} "
            f"confidence: {answer:g} (simulated {chosen['error']:.4f} +- "
            f"{chosen['error_se']:.4f}, upper bound {chosen['upper']:.4f}, {replicates} "
            "replicates on common seeds)"
        )
        if below is not None:
            message += (
                f"; {below['value']:g} gives {below['error']:.4f} (bound {below['upper']:.4f})"
            )
        if found is None:
            message += "; the surrogate found no value, simulation did"
    return DesignResult(
        vary,
        target_error,
        (low, high),
        found,
        found_error,
        answer,
        chosen["error"],
        chosen["error_se"],
        search.tried(),
        message,
        upper_bound=chosen["upper"],
        below=below,
        above=above,
    )


def _surrogate_bracket(scenario, surrogate, target_error, vary, low, high):
    """The surrogate's first value (in the helpful order) that meets the target."""
    _, _, direction = _allowed(scenario, vary)
    grid = sorted(
        {
            _value(vary, 10 ** (math.log10(low) + (math.log10(high) - math.log10(low)) * i / 400))
            for i in range(401)
        }
    )
    if direction < 0:
        grid = grid[::-1]
    for value in grid:
        err = surrogate.predict(with_value(scenario, vary, value)).error
        if err <= target_error:
            return value, err
    return None, None


class _Search:
    """Simulated errors by value, and the bracketing search over them."""

    def __init__(self, scenario, vary, replicates, seed, target, low, high, direction):
        self.scenario, self.vary = scenario, vary
        self.replicates, self.seed, self.target = replicates, seed, target
        self.low, self.high, self.direction = low, high, direction
        self.results: dict[float, dict[str, float]] = {}

    def evaluate(self, value: float) -> dict[str, float]:
        value = _value(self.vary, min(max(value, self.low), self.high))
        if value not in self.results:
            error, se, _ = simulate_mean(
                with_value(self.scenario, self.vary, value), self.replicates, self.seed
            )
            self.results[value] = {
                "value": value,
                "error": error,
                "error_se": se,
                "upper": error + Z_ONE_SIDED * se,
            }
        return self.results[value]

    def meets(self, value: float) -> bool:
        return self.evaluate(value)["upper"] <= self.target

    def toward(self, value: float, helpful: bool, factor: float = 2.0) -> float:
        """A value ``factor`` times further in the helpful (or unhelpful) direction."""
        up = (self.direction > 0) == helpful
        moved = value * factor if up else value / factor
        moved = _value(self.vary, min(max(moved, self.low), self.high))
        if moved == value and self.vary == "n_robots":
            moved = min(max(value + (1 if up else -1), self.low), self.high)
        return moved

    def run(self, start: float | None) -> float | None:
        """The first value (in the helpful order) that meets the target, or None."""
        if start is None:
            start = self.high if self.direction > 0 else self.low
        start = _value(self.vary, start)
        good = bad = None
        value = start
        while len(self.results) < MAX_SIMULATIONS:
            if self.meets(value):
                good = value
                nxt = self.toward(value, helpful=False)
                if nxt == value:
                    return value  # the range's least helpful end already meets it
                if bad is not None:
                    break
                value = nxt
            else:
                bad = value
                nxt = self.toward(value, helpful=True)
                if nxt == value:
                    return None  # the range's most helpful end misses
                if good is not None:
                    break
                value = nxt
            if good is not None and bad is not None:
                break
        if good is None or bad is None:
            return good
        while not self._narrow(bad, good) and len(self.results) < MAX_SIMULATIONS:
            middle = self._middle(bad, good)
            if self.meets(middle):
                good = middle
            else:
                bad = middle
        return good

    def _middle(self, a: float, b: float) -> float:
        if self.vary == "n_robots":
            return (int(a) + int(b)) // 2
        return math.sqrt(a * b)

    def _narrow(self, bad: float, good: float) -> bool:
        if self.vary == "n_robots":
            return abs(good - bad) <= 1
        return abs(good - bad) <= RELATIVE_TOLERANCE * abs(good)

    def neighbours(self, answer: float) -> tuple[dict | None, dict | None]:
        """The simulations either side of ``answer``: the nearest value that misses, and
        the next value past it (simulated here if it was not yet)."""
        misses = [v for v, r in self.results.items() if r["upper"] > self.target]
        worse = [v for v in misses if (v < answer) == (self.direction > 0)]
        below = None
        if worse:
            below = self.results[min(worse, key=lambda v: abs(v - answer))]
        step = 1 if self.vary == "n_robots" else RELATIVE_TOLERANCE * answer
        beyond = answer + step if self.direction > 0 else answer - step
        above = None
        if self.low <= beyond <= self.high:
            above = self.evaluate(beyond)
        return below, above

    def best(self) -> dict[str, float]:
        return min(self.results.values(), key=lambda r: r["upper"])

    def tried(self) -> list[dict[str, float]]:
        return sorted(self.results.values(), key=lambda r: r["value"])
