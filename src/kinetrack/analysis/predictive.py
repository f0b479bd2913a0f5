"""Predictive validation of the regime coordinates (docs/model.md section 11, paper Tables 1-2).

The model is quadratic ridge regression: degree-2 polynomial features of the feature set,
standardized, then ``Ridge(alpha=1)``, fitted to condition means of ``error``. Lambda
enters as ``log10 Lambda`` by default (``log_coverage=False`` uses raw Lambda). Scores
are averaged over folds: 5-fold CV (shuffled, seeded) and the held-out-level folds (one
fold per (parameter, level), trained on the other levels of that parameter).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:  # scikit-learn loads when a model is fitted, not with the surrogate
    from sklearn.pipeline import Pipeline

FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "X": ("staleness",),
    "Lambda": ("coverage",),
    "Lambda, X": ("coverage", "staleness"),
}
HELD_OUT_PARAMETERS = ("n_robots", "arena_side", "comm_radius", "target_speed")


def quadratic_ridge(alpha: float = 1.0) -> Pipeline:
    """Degree-2 polynomial features, standardized, then ridge regression."""
    from sklearn.linear_model import Ridge
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    return make_pipeline(
        PolynomialFeatures(2, include_bias=False), StandardScaler(), Ridge(alpha=alpha)
    )


def design_matrix(means: pd.DataFrame, features: Sequence[str], log_coverage: bool) -> np.ndarray:
    """Columns of the feature set, with Lambda as log10 when ``log_coverage``."""
    cols = []
    for name in features:
        values = means[name].to_numpy(float)
        cols.append(np.log10(values) if name == "coverage" and log_coverage else values)
    return np.column_stack(cols)


def _scores(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float]:
    from sklearn.metrics import mean_absolute_error, mean_squared_error, r2_score

    return {
        "rmse": float(np.sqrt(mean_squared_error(y_true, y_pred))),
        "mae": float(mean_absolute_error(y_true, y_pred)),
        "r2": float(r2_score(y_true, y_pred)) if len(y_true) > 1 else np.nan,
    }


@dataclass(frozen=True)
class PredictiveValidation:
    """Per-fold scores of every feature set under one validation scheme."""

    scheme: str
    folds: pd.DataFrame  # feature_set, fold, rmse, mae, r2

    def summary(self) -> pd.DataFrame:
        """Mean RMSE, MAE and R^2 over folds, one row per feature set (in paper order)."""
        order = {name: i for i, name in enumerate(FEATURE_SETS)}
        out = self.folds.groupby("feature_set")[["rmse", "mae", "r2"]].mean().reset_index()
        return out.sort_values("feature_set", key=lambda s: s.map(order)).reset_index(drop=True)

    def to_frame(self) -> pd.DataFrame:
        out = self.summary()
        out.insert(0, "scheme", self.scheme)
        return out


def cross_validation(
    means: pd.DataFrame,
    n_splits: int = 5,
    seed: int = 2026,
    log_coverage: bool = True,
    alpha: float = 1.0,
    target: str = "error",
) -> PredictiveValidation:
    """K-fold CV of each feature set on condition means (paper Table 1).

    Examples
    --------
    >>> from kinetrack.analysis.predictive import cross_validation
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-quick"))
    >>> scores = cross_validation(means).to_frame()
    >>> scores["feature_set"].tolist(), scores.columns.tolist()[2:]
    (['X', 'Lambda', 'Lambda, X'], ['rmse', 'mae', 'r2'])
    """
    from sklearn.model_selection import KFold

    y = means[target].to_numpy(float)
    rows = []
    splitter = KFold(n_splits, shuffle=True, random_state=seed)
    for name, features in FEATURE_SETS.items():
        x = design_matrix(means, features, log_coverage)
        for fold, (train, test) in enumerate(splitter.split(x)):
            model = quadratic_ridge(alpha).fit(x[train], y[train])
            rows.append(
                {"feature_set": name, "fold": str(fold), **_scores(y[test], model.predict(x[test]))}
            )
    return PredictiveValidation(f"{n_splits}-fold CV", pd.DataFrame(rows))


def held_out_levels(
    means: pd.DataFrame,
    parameters: Sequence[str] = HELD_OUT_PARAMETERS,
    log_coverage: bool = True,
    alpha: float = 1.0,
    target: str = "error",
) -> PredictiveValidation:
    """Hold out each level of each parameter in turn (paper Table 2: 16 folds).

    Examples
    --------
    >>> from kinetrack.analysis.predictive import held_out_levels
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-quick"))
    >>> held_out_levels(means).to_frame()["feature_set"].tolist()
    ['X', 'Lambda', 'Lambda, X']
    """
    y = means[target].to_numpy(float)
    rows = []
    for name, features in FEATURE_SETS.items():
        x = design_matrix(means, features, log_coverage)
        for parameter in parameters:
            for level in sorted(means[parameter].unique()):
                test = means[parameter].to_numpy() == level
                model = quadratic_ridge(alpha).fit(x[~test], y[~test])
                rows.append(
                    {
                        "feature_set": name,
                        "fold": f"{parameter}={level:g}",
                        **_scores(y[test], model.predict(x[test])),
                    }
                )
    return PredictiveValidation("held-out levels", pd.DataFrame(rows))
