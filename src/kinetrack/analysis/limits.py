"""Geometry limit, motion robustness, encounter lemma and Gamma (docs/model.md section 11)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from kinetrack import theory


@dataclass(frozen=True)
class GeometryLimit:
    """Error against target speed beside e_inf; ``table`` has one row per (protocol, v_t)."""

    table: pd.DataFrame
    e_inf: float

    def to_frame(self) -> pd.DataFrame:
        return self.table.copy()


def geometry_limit(means: pd.DataFrame) -> GeometryLimit:
    """Error against target speed beside e_inf, one row per (protocol, v_t).

    ``means``: condition means of a target-speed sweep. Adds ``e_inf`` and
    ``gap = e_inf - error`` (positive: below the geometry reference).

    Examples
    --------
    >>> from kinetrack.analysis.limits import geometry_limit
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/geometry-quick"))
    >>> geometry_limit(means).to_frame().columns.tolist()
    ['protocol', 'target_speed', 'staleness', 'error', 'error_se', 'e_inf', 'gap']
    """
    cols = ["protocol", "target_speed", "staleness", "error", "error_se"]
    out = means[[c for c in cols if c in means]].sort_values(["protocol", "target_speed"])
    out = out.reset_index(drop=True)
    out["e_inf"] = theory.GEOMETRY_ERROR
    out["gap"] = out["e_inf"] - out["error"]
    return GeometryLimit(out, theory.GEOMETRY_ERROR)


@dataclass(frozen=True)
class MotionRobustness:
    """Spearman rho of log10(Lambda) vs error with its bootstrap interval, and median
    error by Lambda tertile, for one motion policy."""

    policy: str
    rho: float
    lower: float
    upper: float
    tertile_medians: tuple[float, float, float]
    n_conditions: int

    def to_frame(self) -> pd.DataFrame:
        low, mid, high = self.tertile_medians
        return pd.DataFrame(
            [
                {
                    "policy": self.policy,
                    "spearman_rho": self.rho,
                    "rho_lower": self.lower,
                    "rho_upper": self.upper,
                    "median_error_low_lambda": low,
                    "median_error_mid_lambda": mid,
                    "median_error_high_lambda": high,
                    "conditions": self.n_conditions,
                }
            ]
        )


def motion_robustness(
    means: pd.DataFrame, policy: str, n_boot: int = 2000, level: float = 0.95, seed: int = 2026
) -> MotionRobustness:
    """Rank correlation of coverage and error over conditions (bootstrap over conditions).

    Examples
    --------
    >>> from kinetrack.analysis.limits import motion_robustness
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-lawnmower-quick"))
    >>> result = motion_robustness(means, "lawnmower", n_boot=200)
    >>> result.lower <= result.rho <= result.upper < 0  # more coverage, less error
    True
    """
    x = np.log10(means["coverage"].to_numpy(float))
    y = means["error"].to_numpy(float)
    rho = rank_correlation(x, y)
    rng = np.random.default_rng(seed)
    picks = np.array([rng.integers(0, len(x), len(x)) for _ in range(n_boot)], dtype=np.intp)
    boots = rank_correlations(x[picks], y[picks])
    boots = boots[np.isfinite(boots)]
    tail = (1 - level) / 2
    lower, upper = np.quantile(boots, [tail, 1 - tail])
    order = np.argsort(x, kind="stable")
    thirds = np.array_split(y[order], 3)
    medians = tuple(float(np.median(t)) for t in thirds)
    return MotionRobustness(policy, rho, float(lower), float(upper), medians, len(x))


def _average_ranks(values: np.ndarray) -> np.ndarray:
    """Average ranks (1-based, ties share their mean) along the last axis, the values
    :func:`scipy.stats.rankdata` gives, by pandas: ``scipy.stats`` takes half a second
    to import, and a report worker whose jobs fit no scikit-learn model needs it for
    nothing else."""
    frame = pd.DataFrame(np.atleast_2d(values))
    ranks = frame.rank(axis=1, method="average").to_numpy(float, copy=True)
    return ranks.reshape(np.shape(values))


def rank_correlation(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rho of ``x`` and ``y`` (n,): the Pearson correlation of their average
    ranks (``np.corrcoef``), as :func:`scipy.stats.spearmanr` computes it, to the bit;
    NaN where either does not vary or holds a NaN."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.isnan(x).any() or np.isnan(y).any() or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    ranks = np.column_stack((_average_ranks(x), _average_ranks(y)))
    return float(np.corrcoef(ranks, rowvar=False)[1, 0])


def rank_correlations(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's rho of each row of ``x`` and ``y`` (B, n) at once: the Pearson
    correlation of their average ranks, as :func:`scipy.stats.spearmanr` computes it
    (NaN for a row whose ranks do not vary)."""
    rank_x = _average_ranks(x)
    rank_y = _average_ranks(y)
    rank_x -= rank_x.mean(axis=1, keepdims=True)
    rank_y -= rank_y.mean(axis=1, keepdims=True)
    spread = np.sqrt((rank_x**2).sum(axis=1) * (rank_y**2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.clip((rank_x * rank_y).sum(axis=1) / spread, -1.0, 1.0)


@dataclass(frozen=True)
class EncounterCheck:
    """Measured vs predicted encounter rates and Gamma per condition (``table``)."""

    table: pd.DataFrame

    def summary(self) -> pd.DataFrame:
        """Median and spread of the rate ratio and of Gamma over conditions."""
        t = self.table
        return pd.DataFrame(
            [
                {
                    "conditions": len(t),
                    "median measured/predicted rate": float(t["rate_ratio"].median()),
                    "mean measured/predicted rate": float(t["rate_ratio"].mean()),
                    "median Gamma": float(t["gamma"].median()),
                    "Gamma 10th pct": float(t["gamma"].quantile(0.1)),
                    "Gamma 90th pct": float(t["gamma"].quantile(0.9)),
                }
            ]
        )

    def to_frame(self) -> pd.DataFrame:
        return self.table.copy()


def encounter_check(means: pd.DataFrame) -> EncounterCheck:
    """Measured vs predicted encounter rates and the inefficiency Gamma per condition.

    Adds ``pair_rate_lemma`` (8 v_r r_c / (pi A)), ``pair_rate_predicted`` (with the
    finite-box factor), ``rate_ratio`` (measured / predicted), ``aoi_ideal``
    (pi^2 r_c / (8 v_r Lambda)) and ``gamma`` (measured AoI / ideal AoI).

    Examples
    --------
    >>> from kinetrack.analysis.limits import encounter_check
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-quick"))
    >>> check = encounter_check(means).to_frame()
    >>> len(check), bool((check["gamma"] > 0).all())
    (256, True)
    """
    out = means.copy()
    out["pair_rate_lemma"] = theory.pair_encounter_rate(
        out["robot_speed"], out["comm_radius"], out["arena_side"], finite_box=False
    )
    out["pair_rate_predicted"] = theory.pair_encounter_rate(
        out["robot_speed"], out["comm_radius"], out["arena_side"]
    )
    out["rate_ratio"] = out["pair_encounter_rate"] / out["pair_rate_predicted"]
    out["aoi_ideal"] = theory.ideal_aoi(out["robot_speed"], out["comm_radius"], out["coverage"])
    out["gamma"] = out["aoi"] / out["aoi_ideal"]
    return EncounterCheck(out)
