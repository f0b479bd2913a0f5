"""Staleness response families on run-level data (docs/model.md section 11, paper Table 3).

Each family maps staleness X to error and is fitted by least squares (scipy). Its score
is the RMSE of the pooled out-of-fold predictions of a 5-fold group cross-validation in
which folds never split a condition's runs (``GroupKFold`` on the condition). The RMSE
reduction of the best family over linear gets a paired bootstrap interval that resamples
conditions and recomputes both RMSEs on the same out-of-fold predictions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import curve_fit

from kinetrack.analysis.options import check_connected_threshold


def _linear(x, e0, a):
    return e0 + a * x


def _sqrt(x, e0, a):
    return e0 + a * np.sqrt(np.maximum(x, 0.0))


def _power(x, e0, a, b):
    return e0 + a * np.power(np.maximum(x, 1e-12), b)


def _exp_saturation(x, e0, e_inf, k):
    return e0 + (e_inf - e0) * (1.0 - np.exp(-k * x))


def _logistic(x, low, high, k, mid):
    return low + (high - low) / (1.0 + np.exp(-k * (x - mid)))


def _piecewise(x, e0, a, b, knot):
    return e0 + a * x + b * np.maximum(x - knot, 0.0)


@dataclass(frozen=True)
class Family:
    """A response family: function, starting point and bounds from the data."""

    name: str
    func: Callable
    start: Callable[[np.ndarray, np.ndarray], list[float]]
    bounds: Callable[[np.ndarray, np.ndarray], tuple[list[float], list[float]]]


def _span(x):
    return float(np.max(x) - np.min(x)) or 1.0


FAMILIES: tuple[Family, ...] = (
    Family(
        "linear", _linear, lambda x, y: [y.min(), 1.0], lambda x, y: ([-np.inf] * 2, [np.inf] * 2)
    ),
    Family(
        "square-root",
        _sqrt,
        lambda x, y: [y.min(), 1.0],
        lambda x, y: ([-np.inf] * 2, [np.inf] * 2),
    ),
    Family(
        "power law",
        _power,
        lambda x, y: [y.min(), 1.0, 0.5],
        lambda x, y: ([-np.inf, -np.inf, 1e-3], [np.inf, np.inf, 1.0]),
    ),
    Family(
        "exponential saturation",
        _exp_saturation,
        lambda x, y: [y.min(), y.max(), 2.0 / _span(x)],
        lambda x, y: ([-1.0, -1.0, 1e-6], [2.0, 2.0, 1e3 / _span(x)]),
    ),
    Family(
        "logistic",
        _logistic,
        lambda x, y: [y.min(), y.max(), 4.0 / _span(x), float(np.median(x))],
        lambda x, y: (
            [-1.0, -1.0, 1e-6, x.min() - _span(x)],
            [2.0, 2.0, 1e3 / _span(x), x.max() + _span(x)],
        ),
    ),
    Family(
        "piecewise linear",
        _piecewise,
        lambda x, y: [y.min(), 1.0, -0.5, float(np.median(x))],
        lambda x, y: (
            [-np.inf, -np.inf, -np.inf, float(np.quantile(x, 0.05))],
            [np.inf, np.inf, np.inf, float(np.quantile(x, 0.95))],
        ),
    ),
)
FAMILY_NAMES = tuple(f.name for f in FAMILIES)


def fit_family(family: Family, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares parameters of ``family`` on ``(x, y)``."""
    params, _ = curve_fit(
        family.func, x, y, p0=family.start(x, y), bounds=family.bounds(x, y), maxfev=20000
    )
    return params


@dataclass(frozen=True)
class StalenessFits:
    """Group-CV RMSE per family and subset, with the best family's gain over linear."""

    scores: pd.DataFrame  # subset, family, cv_rmse
    gains: pd.DataFrame  # subset, best, reduction, lower, upper
    curves: dict[str, dict[str, np.ndarray]]  # subset -> family -> params on all data

    def to_frame(self) -> pd.DataFrame:
        return (
            self.scores.pivot(index="family", columns="subset", values="cv_rmse")
            .reindex(list(FAMILY_NAMES))
            .reset_index()
        )


def _oof_predictions(family: Family, x, y, groups, n_splits: int) -> np.ndarray:
    from sklearn.model_selection import GroupKFold  # a quarter second: only where used

    pred = np.empty_like(y)
    for train, test in GroupKFold(n_splits).split(x, y, groups):
        pred[test] = family.func(x[test], *fit_family(family, x[train], y[train]))
    return pred


def subset_kind(label: str) -> str:
    """``"all"`` or ``"connected"``: which of the two subsets a ``subset`` label names."""
    return "all" if label == "all" else "connected"


def staleness_families(
    runs: pd.DataFrame,
    coverage_threshold: float = 0.60,
    n_splits: int = 5,
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 2026,
) -> StalenessFits:
    """Fit every family to run-level (X, error), on all runs and on ``Lambda > threshold``.

    Parameters
    ----------
    runs : run table with ``staleness``, ``error``, ``coverage`` and ``condition``
    coverage_threshold : Lambda above which runs form the connected subset (paper: 0.60)

    Examples
    --------
    >>> from kinetrack.analysis.staleness import staleness_families
    >>> from kinetrack.studies import load_results
    >>> fits = staleness_families(load_results("report/store/factorial-quick"), n_boot=100)
    >>> fits.to_frame().columns.tolist()  # cross-validated RMSE per family and subset
    ['family', 'Lambda > 0.6', 'all']
    """
    check_connected_threshold(runs[["condition", "coverage"]], coverage_threshold)
    connected = runs[runs["coverage"] > coverage_threshold]
    subsets = {"all": runs, f"Lambda > {coverage_threshold:g}": connected}
    rng = np.random.default_rng(seed)
    score_rows, gain_rows, curves = [], [], {}
    for label, data in subsets.items():
        x = data["staleness"].to_numpy(float)
        y = data["error"].to_numpy(float)
        groups = data["condition"].to_numpy()
        splits = min(n_splits, len(np.unique(groups)))
        preds = {f.name: _oof_predictions(f, x, y, groups, splits) for f in FAMILIES}
        rmse = {name: float(np.sqrt(np.mean((p - y) ** 2))) for name, p in preds.items()}
        score_rows += [{"subset": label, "family": n, "cv_rmse": v} for n, v in rmse.items()]
        curves[label] = {f.name: fit_family(f, x, y) for f in FAMILIES}
        best = min(rmse, key=rmse.get)
        conds, position = np.unique(groups, return_inverse=True)
        runs_of = np.bincount(position, minlength=len(conds))
        sum_lin = np.bincount(position, (preds["linear"] - y) ** 2, minlength=len(conds))
        sum_best = np.bincount(position, (preds[best] - y) ** 2, minlength=len(conds))
        chosen = np.searchsorted(
            conds, np.array([rng.choice(conds, len(conds)) for _ in range(n_boot)])
        ).reshape(n_boot, len(conds))  # resampled conditions, all runs of each
        runs = runs_of[chosen].sum(axis=1)
        boots = np.sqrt(sum_lin[chosen].sum(axis=1) / runs) - np.sqrt(
            sum_best[chosen].sum(axis=1) / runs
        )
        tail = (1 - level) / 2
        lower, upper = np.quantile(boots, [tail, 1 - tail])
        gain_rows.append(
            {
                "subset": label,
                "best": best,
                "reduction": rmse["linear"] - rmse[best],
                "lower": float(lower),
                "upper": float(upper),
                "runs": len(y),
            }
        )
    return StalenessFits(pd.DataFrame(score_rows), pd.DataFrame(gain_rows), curves)
