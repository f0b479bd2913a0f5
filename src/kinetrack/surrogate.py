"""The design surrogate: predict AoI and error without simulating.

Two fitted parts, both from factorial condition means (MODEL.md section 7):

- **Gamma model** (per motion policy): ``log Gamma = a + b u + c u^2`` with
  ``u = log10 Lambda``, so ``AoI ~ Gamma(Lambda) * pi^2 r_c / (8 v_r Lambda)``.
- **Error model** (per estimator): the paper's quadratic ridge on ``(log10 Lambda, X)``
  (degree-2 features, standardized, alpha = 1), with an interval from the 10% and 90%
  quantiles of its 5-fold out-of-fold residuals.

The fitted numbers ship as ``kinetrack/data/surrogate.json``;
``kinetrack surrogate --out FILE`` rebuilds it (runs or reuses the factorial studies).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.model_selection import KFold, cross_val_predict

from kinetrack import theory
from kinetrack.analysis.access import access_band
from kinetrack.analysis.predictive import FEATURE_SETS, design_matrix, quadratic_ridge
from kinetrack.config import Scenario

SURROGATE_FILE = "surrogate.json"
SURROGATE_STUDIES = {  # surrogate part -> (bundled study, changes to its base)
    "crw": ("factorial", {}),
    "lawnmower": ("factorial-lawnmower", {}),
    "constant_velocity": ("factorial", {"estimator": "constant_velocity"}),
}


def fit_gamma(means: pd.DataFrame) -> dict[str, Any]:
    """Quadratic fit of log Gamma in log10 Lambda; returns coefficients and fit quality."""
    u = np.log10(means["coverage"].to_numpy(float))
    ideal = theory.ideal_aoi(means["robot_speed"], means["comm_radius"], means["coverage"])
    log_gamma = np.log(means["aoi"].to_numpy(float) / np.asarray(ideal))
    coef = np.polyfit(u, log_gamma, 2)
    fitted = np.polyval(coef, u)
    resid = log_gamma - fitted
    r2 = 1 - resid.var() / log_gamma.var()
    aoi_pred = np.exp(fitted) * np.asarray(ideal)
    aoi_rmse_rel = float(np.sqrt(np.mean((aoi_pred / means["aoi"].to_numpy(float) - 1) ** 2)))
    return {
        "coef": coef.tolist(),
        "r2_log_gamma": float(r2),
        "rms_relative_aoi_error": aoi_rmse_rel,
        "conditions": len(u),
        "coverage_range": [float(10 ** u.min()), float(10 ** u.max())],
    }


def fit_error_model(means: pd.DataFrame, seed: int = 2026) -> dict[str, Any]:
    """The (log10 Lambda, X) quadratic ridge as plain numbers, with residual quantiles."""
    features = FEATURE_SETS["Lambda, X"]
    x = design_matrix(means, features, log_coverage=True)
    y = means["error"].to_numpy(float)
    model = quadratic_ridge().fit(x, y)
    oof = cross_val_predict(quadratic_ridge(), x, y, cv=KFold(5, shuffle=True, random_state=seed))
    resid = y - oof
    poly, scaler, ridge = (
        model.named_steps[k] for k in ("polynomialfeatures", "standardscaler", "ridge")
    )
    return {
        "powers": poly.powers_.tolist(),
        "mean": scaler.mean_.tolist(),
        "scale": scaler.scale_.tolist(),
        "coef": ridge.coef_.tolist(),
        "intercept": float(ridge.intercept_),
        "residual_q10": float(np.quantile(resid, 0.1)),
        "residual_q90": float(np.quantile(resid, 0.9)),
        "cv_rmse": float(np.sqrt(np.mean(resid**2))),
        "staleness_range": [float(means["staleness"].min()), float(means["staleness"].max())],
    }


@dataclass(frozen=True)
class Prediction:
    """A design as the surrogate sees it."""

    coverage: float
    aoi: float
    staleness: float
    error: float
    error_low: float
    error_high: float
    gamma: float


class Surrogate:
    """Fitted Gamma and error models (see the module docstring)."""

    def __init__(self, data: dict[str, Any]) -> None:
        self.data = data

    @classmethod
    def load(cls, path: str | Path | None = None) -> Surrogate:
        """The shipped surrogate, or one rebuilt into ``path``."""
        if path is None:
            path = Path(str(resources.files("kinetrack") / "data" / SURROGATE_FILE))
        return cls(json.loads(Path(path).read_text()))

    @property
    def access_band(self) -> dict[str, float]:
        """Fitted access transition of the factorial: ``midpoint``, the 25-75% band
        (``band_low``, ``band_high``) and the 95% bootstrap interval of the midpoint
        (``interval_low``, ``interval_high``)."""
        return self.data["access_band"]

    def gamma(self, coverage: float, motion: str = "crw") -> float:
        """Propagation inefficiency Gamma at coverage Lambda for a motion policy."""
        coef = self.data["gamma"][motion]["coef"]
        return float(math.exp(np.polyval(coef, math.log10(coverage))))

    def error(
        self, coverage: float, staleness: float, estimator: str = "last"
    ) -> tuple[float, float, float]:
        """Predicted error and its 10-90% interval at (Lambda, X)."""
        model = self.data["error"][
            "constant_velocity" if estimator == "constant_velocity" else "crw"
        ]
        z = np.array([math.log10(coverage), staleness])
        feats = np.prod(z[None, :] ** np.array(model["powers"]), axis=1)
        feats = (feats - np.array(model["mean"])) / np.array(model["scale"])
        value = float(feats @ np.array(model["coef"]) + model["intercept"])
        value = min(max(value, 0.0), 1.0)
        low = min(max(value + model["residual_q10"], 0.0), 1.0)
        high = min(max(value + model["residual_q90"], 0.0), 1.0)
        return value, low, high

    def predict(self, scenario: Scenario, aoi: float | None = None) -> Prediction:
        """Lambda, AoI (measured if given, else Gamma model), X and error of a design."""
        lam = scenario.coverage
        gamma = self.gamma(lam, scenario.robot_motion)
        if aoi is None:
            aoi = gamma * float(theory.ideal_aoi(scenario.robot_speed, scenario.comm_radius, lam))
            aoi = min(aoi, scenario.duration)
        x = scenario.target_speed * aoi / scenario.d_max
        err, low, high = self.error(lam, x, scenario.estimator)
        return Prediction(lam, aoi, x, err, low, high, gamma)


def build_surrogate(
    out: str | Path,
    store: str | Path,
    workers: int | None = None,
    replicates: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or reuse, under ``store``) the factorial studies and write the surrogate JSON."""
    from kinetrack import __version__
    from kinetrack.analysis.tables import condition_means
    from kinetrack.studies.catalog import get_study
    from kinetrack.studies.runner import run_study
    from kinetrack.studies.spec import make_study

    means = {}
    for part, (name, changes) in SURROGATE_STUDIES.items():
        data = get_study(name).canonical()
        data["base"] = {**data["base"], **changes}
        if changes:
            data["name"] = f"{name}-{part}"
        if replicates is not None:
            data["replicates"] = replicates
        study = make_study(data)
        runs = run_study(study, Path(store) / study.name, workers=workers, progress=progress)
        means[part] = condition_means(runs)
    band = access_band(means["crw"], n_boot=200)
    points = means["crw"][
        ["n_robots", "arena_side", "comm_radius", "target_speed", "coverage", "staleness", "error"]
    ]
    payload = {
        "kinetrack_version": __version__,
        "built_from": {p: SURROGATE_STUDIES[p][0] for p in SURROGATE_STUDIES},
        "replicates": int(replicates or get_study("factorial").replicates),
        "gamma": {"crw": fit_gamma(means["crw"]), "lawnmower": fit_gamma(means["lawnmower"])},
        "error": {
            "crw": fit_error_model(means["crw"]),
            "constant_velocity": fit_error_model(means["constant_velocity"]),
        },
        "access_band": {
            "midpoint": band.midpoint,
            "band_low": band.band[0],
            "band_high": band.band[1],
            "interval_low": band.interval[0],
            "interval_high": band.interval[1],
        },
        "factorial_points": points.round(6).to_dict(orient="list"),
    }
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(payload, indent=1))
    return payload
