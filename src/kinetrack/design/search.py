"""The sequential search of an inverse design: runs spent where the answer is uncertain,
on common seeds, pooled by a monotone fit (docs/model.md section 12, "Inverse design")."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from kinetrack.analysis.monotone import (
    bootstrap_crossings,
    crossing,
    power_fit,
    value_statistic,
)
from kinetrack.config import DESIGN_MAX_RUNS, ConfigError, Scenario
from kinetrack.design.answer import CONFIDENCE, DesignResult, _value, with_value

Z_ONE_SIDED = 1.2815515655446004  # the standard normal's 90% quantile
INITIAL_VALUES = 5  # values spread over the simulated bracket
INTERVAL_WIDTH = 0.06  # a search stops when its interval spans at most this share
MAX_RUNS = DESIGN_MAX_RUNS  # runs one design may spend
MAX_BRACKET = 12  # values tried to bracket the answer
BOOTSTRAP_DRAWS = 400
OUTSIDE_SHARE = 0.05  # bootstrap answers beyond the values tried that call for more values
WINDOW = 1.25  # the fit uses the values within this factor of the answer (and one either side)
DECIDE_REPLICATES = 40  # runs the answer needs before a search may stop
SPREAD = (0.1, 0.25, 0.5, 0.75, 0.9)  # run-error quantiles shown at the answer


class SequentialSearch:
    """The runs of one design search, by value, and the rounds that spend them."""

    def __init__(
        self,
        scenario: Scenario,
        vary: str,
        replicates: int,
        seed: int,
        target: float,
        allowed: tuple[float, float, int],
        quantile: float | None,
        budget: int,
        progress: Callable[[int, str], None] | None,
    ) -> None:
        self.scenario, self.vary, self.replicates, self.seed = scenario, vary, replicates, seed
        self.target, self.quantile, self.budget = target, quantile, budget
        self.low, self.high, self.direction = allowed
        self.progress = progress
        self.parts: list[pd.DataFrame] = []
        self.count: dict[float, int] = {}
        self.crossings = np.zeros(0)
        self.estimate = math.nan
        self.decided = False
        self.fit = None
        self.used: list[float] = []

    # ---- runs ------------------------------------------------------------------------
    @property
    def spent(self) -> int:
        return sum(self.count.values())

    def ensure(self, value: float, replicates: int, force: bool = False) -> float:
        """Run ``value`` up to ``replicates`` replicates (keys 0..replicates-1), within
        the budget unless ``force`` (the answer itself is always measured)."""
        from kinetrack.engine.simulate import simulate

        value = _value(self.vary, min(max(value, self.low), self.high))
        have = self.count.get(value, 0)
        more = replicates - have if force else min(replicates - have, self.budget - self.spent)
        if more > 0:
            runs = simulate(
                with_value(self.scenario, self.vary, value), more, self.seed,
                first_replicate=have,
            )  # fmt: skip
            part = runs[["replicate", "error", "informed_fraction"]].copy()
            part.insert(0, "value", float(value))
            self.parts.append(part)
            self.count[value] = have + more
        return value

    def table(self) -> pd.DataFrame:
        return pd.concat(self.parts, ignore_index=True)

    def statistic(self, value: float) -> float:
        table = self.table()
        errors = table.loc[table["value"] == value, "error"]
        return float(errors.mean() if self.quantile is None else errors.quantile(self.quantile))

    def _say(self, text: str) -> None:
        if self.progress is not None:
            self.progress(self.spent, text)

    # ---- the rounds ------------------------------------------------------------------
    def toward(self, value: float, helpful: bool, factor: float = 1.5) -> float:
        """A value ``factor`` times further in the helpful (or unhelpful) direction."""
        up = (self.direction > 0) == helpful
        moved = _value(self.vary, min(max(value * factor if up else value / factor, self.low),
                                      self.high))  # fmt: skip
        if moved == value and self.vary == "n_robots":
            moved = min(max(value + (1 if up else -1), self.low), self.high)
        return moved

    def end(self, helpful: bool) -> float:
        """The range's most (or least) helpful value."""
        up = (self.direction > 0) == helpful
        return _value(self.vary, self.high if up else self.low)

    def run(self, start: float | None) -> None:
        if start is None:
            start = math.sqrt(self.low * self.high)
        good, bad = self._bracket(_value(self.vary, start))
        if good is None or bad is None:
            return
        ends = sorted((good, bad))
        for i in range(INITIAL_VALUES):
            share = i / (INITIAL_VALUES - 1)
            self.ensure(math.exp(math.log(ends[0]) * (1 - share) + math.log(ends[1]) * share),
                        self.replicates)  # fmt: skip
        while self.spent < self.budget:
            self._fit()
            if self.decided:
                break
            self._spend()
        self._fit()

    def _bracket(self, value: float) -> tuple[float | None, float | None]:
        """A value that meets the target (by its runs' statistic) and one that misses."""
        good = bad = None
        for step in range(MAX_BRACKET):
            value = self.ensure(value, self.replicates)
            meets = self.statistic(value) <= self.target
            if meets:
                good = value
            else:
                bad = value
            if good is not None and bad is not None:
                break
            moved = self.toward(value, helpful=not meets)
            if moved == value:  # the range's end: all of it meets, or none of it does
                break
            if step == MAX_BRACKET - 2:  # the walk's last value: the range's end itself
                moved = self.end(helpful=not meets)
            value = moved
        self._say(f"bracketed {self.vary} by simulation")
        return good, bad

    def window(self, center: float | None) -> list[float]:
        """The values the fit uses: within ``WINDOW`` of ``center`` and the nearest value
        tried on either side of it (every value tried when there is no center yet)."""
        tried = sorted(self.count)
        if center is None or not math.isfinite(center):
            return tried
        near = {v for v in tried if center / WINDOW <= v <= center * WINDOW}
        below = [v for v in tried if v < center]
        above = [v for v in tried if v >= center]
        near |= set(below[-1:]) | set(above[:1])
        return sorted(near)

    def _fit(self) -> None:
        """The answer and its interval from the runs near the crossing."""
        table = self.table()
        larger_helps = self.direction > 0
        center = None
        for _ in range(2):  # every value, then the values near where that crossed
            used = self.window(center)
            part = table[table["value"].isin(used)]
            stats = value_statistic(part, quantile=self.quantile)
            fit = power_fit(stats["value"], stats["statistic"], stats["runs"], larger_helps)
            estimate = crossing(fit, self.target, larger_helps)
            if center is not None and not math.isfinite(estimate):
                break  # the values near did not cross: keep the fit over every value
            self.fit, self.used, self.estimate, kept = fit, used, estimate, part
            if not math.isfinite(estimate):
                break
            center = estimate
        part = kept
        self.crossings = bootstrap_crossings(
            part, self.target, larger_helps, quantile=self.quantile, draws=BOOTSTRAP_DRAWS,
            seed=self.seed,
        )  # fmt: skip
        low, high = self.interval()
        if low is None:
            self.decided = False
            return
        answer = self.answer()
        if self.vary == "n_robots":
            width_ok = high - low <= max(2, round(INTERVAL_WIDTH * answer))
        else:
            width_ok = high <= low * (1 + INTERVAL_WIDTH)
        anchor = min(used, key=lambda v: abs(v - answer))
        enough = self.count.get(anchor, 0) >= DECIDE_REPLICATES
        self.decided = bool(width_ok and enough)
        self._say(f"{self.vary} {answer:g} (90% interval {low:g}-{high:g})")

    def answer(self) -> float | None:
        """The fit's crossing (the median bootstrap answer's counterpart), whole robots
        rounded up; the least helpful value tried when all of them meet."""
        if math.isnan(self.estimate):
            return None
        if math.isinf(self.estimate):
            tried = list(self.count)
            return min(tried) if self.direction > 0 else max(tried)
        value = self.estimate
        return float(math.ceil(value - 1e-9)) if self.vary == "n_robots" else value

    def _clipped(self) -> np.ndarray:
        """The bootstrap answers, those beyond the values tried put at the last value."""
        tried = np.array(sorted(self.count), float)
        beyond = np.inf if self.direction > 0 else -np.inf
        draws = np.nan_to_num(self.crossings, nan=beyond, posinf=tried[-1], neginf=tried[0])
        return np.clip(draws, tried[0], tried[-1])

    def interval(self) -> tuple[float | None, float | None]:
        """The 5th and 95th percentiles of the bootstrap answers (None while more than 5%
        of them fall outside the values tried)."""
        if self.crossings.size == 0:
            return None, None
        draws = self.crossings
        if np.mean(~np.isfinite(draws)) > OUTSIDE_SHARE:
            return None, None
        clipped = self._clipped()
        tail = (1.0 - CONFIDENCE) / 2 * 100
        low, high = np.percentile(clipped, [tail, 100 - tail])
        if self.vary == "n_robots":
            return float(math.ceil(low - 1e-9)), float(math.ceil(high - 1e-9))
        return float(low), float(high)

    def _spend(self) -> None:
        """One round: extend the values tried if the answer may lie beyond them; else
        try the crossing and double the replicates around it."""
        draws = self.crossings
        tried = sorted(self.count)
        least, most = (tried[0], tried[-1]) if self.direction > 0 else (tried[-1], tried[0])
        used = self.used
        before = self.spent
        # Bootstrap answers beyond the values fitted: past the range tried, try further;
        # inside it, the answer is not yet precise (more replicates, below).
        if np.mean(draws == (-np.inf if self.direction > 0 else np.inf)) > OUTSIDE_SHARE:
            if least in used:
                self.ensure(self.toward(least, helpful=False), self.count[least])
        elif np.mean(np.isnan(draws)) > OUTSIDE_SHARE and most in used:
            self.ensure(self.toward(most, helpful=True), self.count[most])
        if self.spent > before:
            return
        answer = self.answer()
        level = max(self.count[v] for v in used)
        if answer is None or math.isinf(self.estimate):  # the fit crossed nowhere: more runs
            for value in used:
                self.ensure(value, 2 * self.count[value])
            return
        if all(abs(v - answer) > 0.01 * answer for v in tried):
            self.ensure(answer, level)
            return
        # The level at the crossing is what the replicates pin down (common seeds make
        # the slope between values precise with fewer): double the runs of the answer
        # and of its neighbours in the fit.
        anchor = min(used, key=lambda v: abs(v - answer))
        lower = [v for v in used if v < anchor]
        upper = [v for v in used if v > anchor]
        target = 2 * self.count[anchor]
        for value in [anchor, *lower[-1:], *upper[:1]]:
            self.ensure(value, target)

    # ---- the outcome -----------------------------------------------------------------
    def result(self, found, found_error) -> DesignResult:
        if not self.parts:
            raise ConfigError(f"no simulation ran for {self.vary}")
        table = self.table()
        stats = value_statistic(table, quantile=self.quantile)
        simulations = []
        for row in stats.itertuples():
            errors = table.loc[table["value"] == row.value, "error"]
            simulations.append({
                "value": _value(self.vary, row.value), "runs": int(row.runs),
                "error": float(errors.mean()), "error_se": float(row.se) if self.quantile is None
                else float(errors.std(ddof=1) / math.sqrt(len(errors))),
                "statistic": float(row.statistic),
                "fitted": float(self.fit.at(row.value)) if row.value in self.used else None,
                "upper": float(errors.mean() + Z_ONE_SIDED * errors.std(ddof=1)
                               / math.sqrt(len(errors))),
            })  # fmt: skip
        answer = self.answer()
        low, high = self.interval()
        criterion = "mean error" if self.quantile is None else f"{self.quantile:.0%} of runs' error"
        which = "smallest" if self.direction > 0 else "largest"
        if answer is None:
            # on a tie, the most helpful value tried (a tie at 1.0 means no run saw the target)
            best = min(simulations, key=lambda s: (s["statistic"], -self.direction * s["value"]))
            tied = all(s["statistic"] == best["statistic"] for s in simulations)
            message = (
                f"no {self.vary} in [{self.low:g}, {self.high:g}] reaches {criterion} <= "
                f"{self.target:g}: the best value tried, {best['value']:g}, simulates to "
                f"{best['statistic']:.4f} ({self.spent} runs)"
            )
            if tied and len(simulations) > 1:
                message = (
                    f"no {self.vary} in [{self.low:g}, {self.high:g}] reaches {criterion} <= "
                    f"{self.target:g}: every value tried simulates to {best['statistic']:.4f}, "
                    f"even the most helpful, {best['value']:g} ({self.spent} runs)"
                )
            most = self.end(helpful=True)
            if most not in self.count:  # the runs ran out before the range's end
                tried = sorted(self.count)
                message = (
                    f"no {self.vary} tried ({tried[0]:g} to {tried[-1]:g}) reaches {criterion} "
                    f"<= {self.target:g}: the best, {best['value']:g}, simulates to "
                    f"{best['statistic']:.4f} ({self.spent} runs); {most:g}, the range's end, "
                    "was not reached: raise `max_runs`"
                )
            if best["statistic"] <= self.target:
                message = (
                    f"{self.vary} = {best['value']:g} simulates to {criterion} "
                    f"{best['statistic']:.4f} <= {self.target:g}, but {self.spent} runs did "
                    "not place the smallest value that does; raise `max_runs`"
                )
            if found is not None:
                message = (
                    f"the surrogate suggests {self.vary} = {found:g}, but simulation does not "
                    "reach it; " + message
                )
            return DesignResult(
                self.vary, self.target, (self.low, self.high), found, found_error, None,
                best["error"], best["error_se"], simulations, message, runs=self.spent,
                quantile=self.quantile,
            )  # fmt: skip
        answer = self.ensure(answer, max(self.count.values()), force=True)
        table = self.table()
        errors = table.loc[table["value"] == answer, "error"]
        informed = table.loc[table["value"] == answer, "informed_fraction"]
        statistic = float(
            errors.mean() if self.quantile is None else errors.quantile(self.quantile)
        )
        se = float(errors.std(ddof=1) / math.sqrt(len(errors)))
        if self.quantile is not None:
            se = _quantile_se(errors.to_numpy(), self.quantile, self.seed)
        spread = {f"q{int(q * 100):02d}": float(errors.quantile(q)) for q in SPREAD}
        spread["mean"] = float(errors.mean())
        never = int((informed == 0).sum())
        interval_text = f"{low:g}-{high:g}" if low is not None else "not decided"
        inside = self.fit is not None and self.fit.low <= answer <= self.fit.high
        fitted = float(self.fit.at(answer)) if inside else math.nan
        message = (
            f"{which} {self.vary} with {criterion} <= {self.target:g}: {answer:g} "
            f"({CONFIDENCE:.0%} interval {interval_text}); the fit gives {fitted:.3f} at "
            f"{answer:g}, its {len(errors)} runs {statistic:.3f} +- {se:.3f}; {self.spent} "
            "runs in all, on common seeds"
        )
        if not self.decided:
            message += (
                f"; the interval is wider than {INTERVAL_WIDTH:.0%} of the answer after "
                f"{self.spent} runs (raise `max_runs` to narrow it)"
            )
        if never:
            message += f"; {never} of those runs never saw the target"
        if found is None:
            message += "; the surrogate found no value, simulation did"
        below, above = _either_side(simulations, answer)
        return DesignResult(
            self.vary, self.target, (self.low, self.high), found, found_error, answer,
            statistic, se, simulations, message, upper_bound=statistic + Z_ONE_SIDED * se,
            below=below, above=above, interval=(low, high) if low is not None else None,
            runs=self.spent, answer_runs=len(errors), quantile=self.quantile, spread=spread,
            never_saw=never, decided=self.decided,
        )  # fmt: skip


def _either_side(simulations: list[dict], answer: float) -> tuple[dict | None, dict | None]:
    lower = [s for s in simulations if s["value"] < answer]
    higher = [s for s in simulations if s["value"] > answer]
    return (lower[-1] if lower else None), (higher[0] if higher else None)


def _quantile_se(errors: np.ndarray, quantile: float, seed: int, draws: int = 400) -> float:
    """Bootstrap standard error of a sample quantile."""
    rng = np.random.default_rng([int(seed), 0x71756E74])
    picks = errors[rng.integers(0, errors.size, (draws, errors.size))]
    return float(np.quantile(picks, quantile, axis=1).std(ddof=1))
