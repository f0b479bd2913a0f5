"""Lineage (docs/model.md section 14): Gamma predicted from path statistics against the
measured Gamma, over a study's conditions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from kinetrack import theory


@dataclass(frozen=True)
class GammaAgreement:
    """``table``: per condition, ``gamma_measured``, ``gamma_paths``, ``gamma_ratio``;
    ``r2``: 1 - SS_res / SS_tot of the path estimate as a prediction of the measured
    Gamma (no fitted constant); ``r2_log`` the same on log10 Gamma; ``pearson_r``."""

    table: pd.DataFrame
    r2: float
    r2_log: float
    pearson_r: float

    def summary(self) -> pd.DataFrame:
        ratio = self.table["gamma_ratio"]
        return pd.DataFrame(
            [
                {
                    "conditions": len(self.table),
                    "R^2": self.r2,
                    "R^2 (log10)": self.r2_log,
                    "Pearson r": self.pearson_r,
                    "median paths/measured": float(ratio.median()),
                    "10th pct": float(ratio.quantile(0.1)),
                    "90th pct": float(ratio.quantile(0.9)),
                }
            ]
        )


def _r2(observed: np.ndarray, predicted: np.ndarray) -> float:
    residual = np.sum((observed - predicted) ** 2)
    total = np.sum((observed - observed.mean()) ** 2)
    return float(1.0 - residual / total) if total > 0 else float("nan")


def gamma_agreement(means: pd.DataFrame) -> GammaAgreement:
    """Compare :func:`~kinetrack.theory.gamma_paths` with the measured Gamma on condition
    means (``aoi``, ``hops_mean``, ``encounter_rate``, ``robot_speed``, ``comm_radius``,
    ``coverage``); conditions with no encounters (no finite estimate) are left out.

    Examples
    --------
    >>> from kinetrack.analysis.lineage import gamma_agreement
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-quick"))
    >>> agreement = gamma_agreement(means)
    >>> -1.0 <= agreement.pearson_r <= 1.0
    True
    """
    table = theory.compare_gamma(means)
    table = table[np.isfinite(table["gamma_paths"]) & (table["gamma_paths"] > 0)]
    measured = table["gamma_measured"].to_numpy(float)
    paths = table["gamma_paths"].to_numpy(float)
    return GammaAgreement(
        table.reset_index(drop=True),
        _r2(measured, paths),
        _r2(np.log10(measured), np.log10(paths)),
        float(np.corrcoef(measured, paths)[0, 1]),
    )
