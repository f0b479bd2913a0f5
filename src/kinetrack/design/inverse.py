"""Inverse design by simulation: the smallest team (or radio, or sensing radius), or the
largest arena, that reaches a target error, with an interval; and the frontier of such
answers over a second field.

The surrogate suggests where to look; simulations on common seeds decide
(:mod:`kinetrack.design.search`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kinetrack.config import DESIGN_PARAMETERS, ConfigError, Scenario
from kinetrack.design.answer import (  # noqa: F401  (the design's API, here too)
    CONFIDENCE,
    DesignResult,
    _value,
    with_value,
)
from kinetrack.design.search import MAX_RUNS, SequentialSearch
from kinetrack.design.surrogate import Surrogate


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


def design(
    scenario: Scenario,
    target_error: float,
    vary: str,
    *,
    replicates: int = 10,
    seed: int = 2026,
    surrogate: Surrogate | None = None,
    quantile: float | None = None,
    max_runs: int = MAX_RUNS,
    progress: Callable[[int, str], None] | None = None,
) -> DesignResult:
    """Smallest ``vary`` (largest for ``arena_side``) whose error reaches
    ``target_error``, with a 90% interval.

    The surrogate suggests where to start; simulation decides, on common seeds (replicate
    ``r`` has the same seed key at every value). The search brackets the answer with
    ``replicates`` runs a value, spreads a few values over the bracket, and then, round
    by round, doubles the replicates of the answer and its neighbours (and tries the
    crossing itself) until the 90% bootstrap interval of the answer spans at most 6% of
    it (two robots at least), or ``max_runs`` runs are spent. The error is fitted
    against the parameter by a power law whose slope keeps the physics' sign, over the
    values near the crossing (:mod:`kinetrack.analysis.monotone`; docs/model.md section
    12): the criterion is the mean run error, or with ``quantile`` q, the q-quantile of the
    run errors (a share q of deployments meets the target). For a team of groups, see
    :func:`with_value`. ``progress(runs, text)`` hears of every round.

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> from kinetrack.design.inverse import design
    >>> result = design(make_scenario(duration=50.0), target_error=0.5, vary="n_robots",
    ...                 replicates=4, max_runs=120)
    >>> low, high = result.interval
    >>> result.parameter, bool(low <= result.confirmed_value <= high)
    ('n_robots', True)
    """
    if vary not in DESIGN_PARAMETERS:
        raise ConfigError(f"vary must be one of {', '.join(DESIGN_PARAMETERS)} (got {vary!r})")
    if not 0 < target_error < 1:
        raise ConfigError(f"target_error must be > 0 and < 1 (got {target_error})")
    if replicates < 2:
        raise ConfigError(f"replicates must be >= 2 for a confidence bound (got {replicates})")
    if quantile is not None and not 0 < quantile < 1:
        raise ConfigError(f"quantile must be > 0 and < 1 (got {quantile})")
    if max_runs < 4 * replicates:
        raise ConfigError(f"max_runs must be >= 4 x replicates = {4 * replicates} (got {max_runs})")
    surrogate = surrogate or Surrogate.load()
    low, high, direction = _allowed(scenario, vary)
    found, found_error = _surrogate_bracket(scenario, surrogate, target_error, vary, low, high)
    search = SequentialSearch(
        scenario, vary, replicates, seed, target_error, (low, high, direction), quantile,
        max_runs, progress,
    )  # fmt: skip
    search.run(found)
    return search.result(found, found_error)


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


MAX_OVER = 12  # values of a frontier's second field


def design_frontier(
    scenario: Scenario,
    target_error: float,
    vary: str,
    over: str,
    values: Sequence[float],
    progress: Callable[[int, str], None] | None = None,
    **options,
) -> list[tuple[float, DesignResult]]:
    """:func:`design` of ``vary`` for each value of a second field ``over`` (any numeric
    scenario field, e.g. ``comm_radius`` or ``robot_speed``): the frontier of the
    designs that meet ``target_error``. ``options`` go to :func:`design`.

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> from kinetrack.design.inverse import design_frontier
    >>> rows = design_frontier(make_scenario(duration=50.0), 0.5, "n_robots", "comm_radius",
    ...                        [8.0, 16.0], replicates=4, max_runs=100)
    >>> [radius for radius, _ in rows]
    [8.0, 16.0]
    """
    from kinetrack.config import NUMERIC_FIELDS

    if over == vary:
        raise ConfigError(f"over must differ from vary (both {vary!r})")
    if over not in NUMERIC_FIELDS:
        allowed = ", ".join(sorted(NUMERIC_FIELDS))
        raise ConfigError(f"over must be a numeric scenario field ({allowed}; got {over!r})")
    if not 1 <= len(values) <= MAX_OVER:
        raise ConfigError(f"over takes 1 to {MAX_OVER} values (got {len(values)})")
    rows = []
    for index, value in enumerate(values):
        base = with_value(scenario, over, value)

        def told(runs: int, text: str, index=index, value=value) -> None:
            if progress is not None:
                progress(runs, f"{over} = {value:g} ({index + 1}/{len(values)}): {text}")

        rows.append((float(value), design(base, target_error, vary, progress=told, **options)))
    return rows


def plot_design_curve(result: DesignResult, path: str | Path, title: str | None = None) -> Path:
    """Write the figure of one design (PNG, PDF or SVG): the simulated error of every value
    tried with its 90% interval, the fitted monotone curve over the values it used, the
    target line, and the answer with its interval."""
    import matplotlib.pyplot as plt
    import pandas as pd

    from kinetrack import plots
    from kinetrack.plots.design import design_curve

    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    design_curve(pd.DataFrame(result.simulations), result, ax=ax, title=title)
    plots.save_figure_file(fig, Path(path), dpi=plots.PNG_DPI)
    plt.close(fig)
    return Path(path)


def plot_frontier(rows: list[tuple[float, DesignResult]], over: str, path: str | Path) -> Path:
    """Write the frontier (PNG, PDF or SVG): the answer for each value of ``over``, with
    its 90% interval."""
    import matplotlib.pyplot as plt

    from kinetrack import plots
    from kinetrack.plots.design import frontier

    fig, ax = plt.subplots(figsize=(6.0, 4.2), constrained_layout=True)
    frontier(frontier_table(rows, over), over, ax=ax)
    plots.save_figure_file(fig, Path(path), dpi=plots.PNG_DPI)
    plt.close(fig)
    return Path(path)


def frontier_table(rows: list[tuple[float, DesignResult]], over: str):
    """One row per value of ``over``: the answer, its interval, the statistic at the
    answer and its standard error, the runs spent, whether the interval was decided."""
    import pandas as pd

    records = []
    for value, result in rows:
        low, high = result.interval if result.interval is not None else (math.nan, math.nan)
        records.append({
            over: value, "parameter": result.parameter, "answer": result.confirmed_value,
            "low": low, "high": high, "error": result.simulated_error,
            "error_se": result.simulated_error_se, "runs": result.runs,
            "decided": result.decided, "target_error": result.target_error,
            "quantile": result.quantile,
        })  # fmt: skip
    return pd.DataFrame(records)


@dataclass
class DesignOutcome:
    """What ``kinetrack design`` answers: one design, or a frontier over ``over``."""

    result: DesignResult | None = None
    frontier: list[tuple[float, DesignResult]] | None = None
    over: str | None = None
    without_failures: DesignResult | None = None

    @property
    def spares(self) -> int | None:
        """Robots the failures cost: the answer with them minus the answer without."""
        with_, without = self.result, self.without_failures
        if without is None or with_.confirmed_value is None or without.confirmed_value is None:
            return None
        return int(with_.confirmed_value) - int(without.confirmed_value)

    def to_dict(self) -> dict[str, Any]:
        if self.frontier is None and self.without_failures is not None:
            return {
                **self.result.to_dict(),
                "without_failures": self.without_failures.to_dict(),
                "spares": self.spares,
            }
        if self.frontier is None:
            return self.result.to_dict()
        return {
            "over": self.over,
            "frontier": [{self.over: value, **result.to_dict()} for value, result in self.frontier],
        }

    def lines(self) -> list[str]:
        """The account for a person."""
        if self.frontier is not None:
            return _frontier_lines(self.frontier, self.over)
        if self.without_failures is None:
            return _result_lines(self.result)
        lines = _result_lines(self.result)
        lines.append("")
        lines.append("the same team without failures (failure_rate = 0, same seeds):")
        lines += ["  " + line for line in _result_lines(self.without_failures)]
        spares = self.spares
        lines.append(
            "spares: failures cost more robots than the search could find"
            if spares is None
            else f"spares: {spares:+d} robots (n_robots {self.result.confirmed_value:g} with "
            f"failures, {self.without_failures.confirmed_value:g} without; see each 90% "
            "interval above)"
        )
        return lines


def run_design(
    scenario: Scenario,
    target_error: float,
    vary: str,
    *,
    over: str | None = None,
    over_values: Sequence[float] | None = None,
    plot_path: str | Path | None = None,
    progress: Callable[[int, str], None] | None = None,
    spares: bool = False,
    **options: Any,
) -> DesignOutcome:
    """The verb of ``kinetrack design``: :func:`design`, or with ``over``
    :func:`design_frontier`, and its figure at ``plot_path`` (checked first). ``spares``
    (a team whose robots fail, ``vary = "n_robots"``): also size the same team without
    failures, on the same seeds, and say how many spare robots the failures cost."""
    from kinetrack.outputs import check_output_file

    if spares:
        _check_spares(scenario, vary, over)
    if plot_path is not None:
        plot_path = check_output_file(Path(plot_path), (".png", ".pdf", ".svg"), "plot")
    if over is not None:
        rows = design_frontier(
            scenario, target_error, vary, over, over_values or (), progress=progress, **options
        )
        if plot_path is not None:
            plot_frontier(rows, over, plot_path)
        return DesignOutcome(frontier=rows, over=over)
    result = design(scenario, target_error, vary, progress=progress, **options)
    if plot_path is not None:
        plot_design_curve(result, plot_path)
    without = None
    if spares:
        without = design(failure_free(scenario), target_error, vary, progress=progress, **options)
    return DesignOutcome(result=result, without_failures=without)


def failure_free(scenario: Scenario) -> Scenario:
    """``scenario`` with no robot failing (every group's ``failure_rate`` 0)."""
    groups = None
    if scenario.groups is not None:
        groups = [{**g.model_dump(), "failure_rate": 0.0} for g in scenario.groups]
    return scenario.replace(failure_rate=0.0, groups=groups)


def _check_spares(scenario: Scenario, vary: str, over: str | None) -> None:
    if vary != "n_robots" or over is not None:
        raise ConfigError(
            f"spares needs vary = n_robots and no frontier (got vary = {vary}"
            f"{', over = ' + over if over else ''})",
            param="spares",
        )
    if not scenario.may_fail:
        raise ConfigError(
            "spares needs robots that fail: failure_rate must be > 0 (got 0)", param="spares"
        )


def _result_lines(result: DesignResult) -> list[str]:
    vary = result.parameter
    lines = []
    if result.surrogate_value is not None:
        lines.append(
            f"surrogate: {vary} = {result.surrogate_value:g} (predicted error "
            f"{result.surrogate_error:.3f})"
        )
    else:
        low, high = result.allowed_range
        lines.append(f"surrogate: no {vary} in [{low:g}, {high:g}] reaches {result.target_error:g}")
    quantile = "" if result.quantile is None else f" {'q' + format(result.quantile, 'g'):>8}"
    lines.append(
        f"simulated on common seeds: {len(result.simulations)} values, {result.runs} runs "
        f"(fitted: the monotone fit near the answer, over the values it used)"
    )
    lines.append(f"  {vary:>12} {'runs':>6} {'mean error':>11} {'se':>7}{quantile} {'fitted':>8}")
    for sim in result.simulations:
        fitted = "-" if sim["fitted"] is None else f"{sim['fitted']:.4f}"
        shown = "" if result.quantile is None else f" {sim['statistic']:>8.4f}"
        lines.append(
            f"  {sim['value']:>12g} {sim['runs']:>6} {sim['error']:>11.4f} "
            f"{sim['error_se']:>7.4f}{shown} {fitted:>8}"
        )
    lines.append(result.message)
    if result.spread is not None:
        shown = ", ".join(f"{key[1:]}% {value:.3f}" for key, value in result.spread.items()
                          if key != "mean")  # fmt: skip
        lines.append(
            f"run errors at {result.confirmed_value:g} ({result.answer_runs} runs): {shown}; "
            f"{result.never_saw} never saw the target"
        )
    return lines


def _frontier_lines(rows: list[tuple[float, DesignResult]], over: str) -> list[str]:
    first = rows[0][1]
    criterion = "mean error" if first.quantile is None else f"{first.quantile:.0%} of runs' error"
    which = "largest" if first.parameter == "arena_side" else "smallest"
    lines = [
        f"frontier: {which} {first.parameter} with {criterion} <= {first.target_error:g}, "
        f"by {over} (90% intervals; common seeds)",
        f"  {over:>12} {first.parameter:>12} {'90% interval':>16} {'error':>8} {'runs':>6}",
    ]
    for value, result in rows:
        if result.confirmed_value is None:
            lines.append(f"  {value:>12g} {'none':>12} {'-':>16} {'-':>8} {result.runs:>6}")
            continue
        interval = "-" if result.interval is None else "{:g}-{:g}".format(*result.interval)
        lines.append(
            f"  {value:>12g} {result.confirmed_value:>12g} {interval:>16} "
            f"{result.simulated_error:>8.4f} {result.runs:>6}"
        )
    return lines
