"""The design surrogate: predict AoI and error without simulating.

Two fitted parts, both from factorial condition means (docs/model.md section 10):

- **Gamma model** (per motion policy; groups, lossy links and rendezvous as in
  :meth:`Surrogate.predict`): ``log Gamma = a + b u + c u^2`` with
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

from kinetrack import theory
from kinetrack.analysis.predictive import FEATURE_SETS, design_matrix, quadratic_ridge
from kinetrack.config import Scenario

SURROGATE_FILE = "surrogate.json"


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
    from sklearn.model_selection import KFold, cross_val_predict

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

    def outside_data(self, coverage: float, staleness: float, duration: float | None = None) -> str:
        """A sentence when (Lambda, X) lies outside the factorial conditions the models
        were fitted on, or a run of ``duration`` [s] is shorter than theirs ("" inside):
        there Gamma and the error are a quadratic's extrapolation, not a fit to data (and
        a short run's start, before news has spread, weighs more than in theirs)."""
        points = self.data["factorial_points"]
        low, high = min(points["coverage"]), max(points["coverage"])
        x_low, x_high = min(points["staleness"]), max(points["staleness"])
        parts = []
        if not low <= coverage <= high:
            parts.append(f"Lambda = {coverage:.3g} is outside its {low:.3g} to {high:.3g}")
        if not x_low <= staleness <= x_high:
            parts.append(f"X = {staleness:.3g} is outside its {x_low:.3g} to {x_high:.3g}")
        fitted = fitted_settings(self.data["built_from"]["crw"])["duration"]
        if duration is not None and duration < fitted:
            parts.append(
                f"a run of {duration:g} s is shorter than its runs' {fitted:g} s, whose "
                "start, before news has spread, weighs less"
            )
        if not parts:
            return ""
        return (
            f"this design lies outside the surrogate's data ({'; '.join(parts)}): its "
            "Gamma, AoI, X and error here are extrapolations of a fit, not predictions; "
            "`simulate` measures them"
        )

    def unseen_settings(self, scenario: Scenario) -> list[tuple[str, Any, Any]]:
        """(field, the design's value, the value in the surrogate's data) of each of
        :data:`UNSEEN_FIELDS` that the design sets otherwise, in that order."""
        fitted = fitted_settings(self.data["built_from"]["crw"])
        changed = []
        for name in UNSEEN_FIELDS:
            if name == "sense_radius":
                values = sorted({g.sense_radius for g in scenario.team_groups})
                value = values[0] if len(values) == 1 else values
            else:
                value = getattr(scenario, name)
            if value != fitted[name]:
                changed.append((name, value, fitted[name]))
        return changed

    def unseen(self, scenario: Scenario) -> str:
        """A sentence naming the design's settings that the surrogate's data held at
        other values (:meth:`unseen_settings`; "" when it has none): its models cannot
        see their effect, so its predictions there are those of the fitted setting."""
        changed = self.unseen_settings(scenario)
        if not changed:
            return ""
        listed = ", ".join(
            f"`{name}` {_shown(value)} (its data: {_shown(fit)})" for name, value, fit in changed
        )
        return (
            f"this design sets {listed}: the surrogate does not take "
            f"{'these' if len(changed) > 1 else 'that'} in, so it predicts as for its data's "
            "setting; `simulate` measures them"
        )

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
        """Lambda, AoI (measured if given, else Gamma model), X and error of a design.

        Groups enter through generalised coverage and the team's ideal AoI; lossy links
        divide the AoI by the share of contacts that exchange at least once; rendezvous
        and mixed teams use the crw Gamma; robots that fail count as the window's mean
        working team (:func:`working_share`: Lambda and the ideal AoI's encounters scale
        by it, an approximation). ``n_targets`` and ``bandwidth`` are not modelled (with
        unlimited bandwidth each target spreads as one does); ``--simulate`` measures
        them."""
        working = working_share(scenario)
        lam = scenario.coverage * working
        gamma = self.gamma(lam, gamma_motion(scenario))
        if aoi is None:
            aoi = gamma * ideal_aoi_of(scenario) / working / link_delivery(scenario)
            aoi = min(aoi, scenario.duration)
        d_max = scenario.d_max if scenario.occupancy is not None else None
        x = float(theory.staleness(scenario.target_speed, aoi, scenario.arena_side, d_max))
        err, low, high = self.error(lam, x, scenario.estimator)
        return Prediction(lam, aoi, x, err, low, high, gamma)


UNSEEN_FIELDS = (
    "protocol",
    "n_targets",
    "bandwidth",
    "prior",
    "target_motion",
    "obs_noise",
    "uninformed_error",
    "sense_radius",
    "turn_noise",
)
"""Scenario fields that the factorial held at one value and that :meth:`Surrogate.predict`
never reads: it predicts as for the fitted value whatever the design's. (It does read the
factorial's varied fields, motion, estimator, groups, lossy links, failures and maps, and
the run's duration, step and window where they enter: the AoI's cap, lossy contacts and
the working share.)"""


def fitted_settings(study_name: str = "factorial") -> dict[str, Any]:
    """The values of :data:`UNSEEN_FIELDS`, and the ``duration``, of the runs of the
    study the surrogate was fitted on (its base scenario, with its one protocol)."""
    from kinetrack.config import make_scenario
    from kinetrack.studies.catalog import get_study

    study = get_study(study_name)
    base = make_scenario(study.base)
    values = {name: getattr(base, name) for name in UNSEEN_FIELDS}
    values["protocol"] = study.protocols[0]
    values["duration"] = base.duration
    return values


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if value is None:
        return "unlimited"
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    return f"{value:g}"


def working_share(scenario: Scenario) -> float:
    """The expected share of the team still working over the window: each group's
    :func:`~kinetrack.theory.expected_alive_fraction`, weighted by its count (1 when no
    robot can fail)."""
    if not scenario.may_fail:
        return 1.0
    groups = scenario.team_groups
    shares = [
        g.count * float(theory.expected_alive_fraction(
            g.failure_rate, scenario.dt, scenario.n_steps, scenario.window_steps
        ))
        for g in groups
    ]  # fmt: skip
    return max(sum(shares) / scenario.n_robots, 1e-12)


def gamma_motion(scenario: Scenario) -> str:
    """The Gamma model a team uses: ``lawnmower`` when every robot mows, else ``crw``
    (``rendezvous`` robots walk a CRW whenever they are not heading to the point, and a
    mixed team is closer to its walkers than to its mowers)."""
    motions = {g.robot_motion for g in scenario.team_groups}
    return "lawnmower" if motions == {"lawnmower"} else "crw"


def ideal_aoi_of(scenario: Scenario) -> float:
    """Ideal AoI [s]: pi^2 r_c / (8 v_r Lambda), or for groups the team version
    (:func:`~kinetrack.theory.ideal_aoi_team`)."""
    if scenario.groups is None:
        lam = scenario.coverage
        return float(theory.ideal_aoi(scenario.robot_speed, scenario.comm_radius, lam))
    groups = [(g.count, g.robot_speed, g.comm_radius) for g in scenario.groups]
    return theory.ideal_aoi_team(groups, scenario.arena_side)


def link_delivery(scenario: Scenario) -> float:
    """Share of contacts that exchange at least once (1 with perfect links): lossy links
    thin encounters, and the AoI grows as its inverse
    (:func:`~kinetrack.theory.team_contact_delivery`)."""
    if scenario.link_success >= 1.0:
        return 1.0
    groups = [(g.count, g.robot_speed, g.comm_radius) for g in scenario.team_groups]
    share = theory.team_contact_delivery(
        groups, scenario.arena_side, scenario.link_success, scenario.dt
    )
    return max(share, 1e-12)


def gamma_model(coverage, motion: str = "crw"):
    """Propagation inefficiency Gamma(Lambda) fitted from simulation (the shipped surrogate).

    ``log Gamma = a + b u + c u^2`` with ``u = log10 Lambda``, fitted per motion policy
    (``crw`` or ``lawnmower``) to the factorial's condition means; see
    :func:`gamma_fit_quality` for how well it fits. Rebuilt by ``kinetrack surrogate``.
    """
    surrogate = Surrogate.load()
    values = np.vectorize(lambda lam: surrogate.gamma(float(lam), motion))(coverage)
    return values if np.ndim(values) else float(values)


def gamma_fit_quality(motion: str = "crw") -> dict:
    """Fit quality of :func:`gamma_model`: R^2 of log Gamma, rms relative AoI error,
    number of conditions and the coverage range fitted."""
    fit = Surrogate.load().data["gamma"][motion]
    return {k: v for k, v in fit.items() if k != "coef"}


def predicted_aoi(robot_speed, comm_radius, coverage_value, motion: str = "crw"):
    """AoI ~ Gamma(Lambda) * pi^2 r_c / (8 v_r Lambda) [s], without simulating."""
    return gamma_model(coverage_value, motion) * theory.ideal_aoi(
        robot_speed, comm_radius, coverage_value
    )
