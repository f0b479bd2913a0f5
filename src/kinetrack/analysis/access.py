"""Access band: a logistic in log10(Lambda) fitted to condition-mean error (docs/model.md
section 11).

``error(x) = low + (high - low) / (1 + exp(slope * (x - mid)))`` with ``x = log10 Lambda``;
the inflection ``10**mid`` is the access transition. The reported midpoint is where the
fitted drop is ``midpoint_quantile`` complete (default 0.5, the inflection). Two bands are
reported: where the drop is between ``quantiles`` (default 25% and 75%) complete, and the
bootstrap interval (default 95%) of the midpoint over resampled conditions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import curve_fit

from kinetrack.errors import ConfigError

MIN_COVERAGE_LEVELS = 5
"""Distinct Lambda values a logistic fit needs: one more than its four parameters. With
fewer, the fit stays at its start and returns a band that the data never chose."""


def logistic_drop(x, low, high, slope, mid):
    """Falling logistic from ``high`` to ``low`` centred at ``mid`` (``slope`` > 0)."""
    return low + (high - low) / (1.0 + np.exp(slope * (x - mid)))


@dataclass(frozen=True)
class AccessBand:
    """Fitted access transition.

    ``midpoint`` is Lambda where the drop is ``midpoint_quantile`` complete (the
    ``inflection`` by default); ``band`` the Lambda range where the drop is ``quantiles``
    complete; ``interval`` the bootstrap ``level`` interval of the midpoint.
    """

    low: float
    high: float
    slope: float
    midpoint: float
    band: tuple[float, float]
    interval: tuple[float, float]
    quantiles: tuple[float, float]
    level: float
    n_conditions: int
    inflection: float

    def predict(self, coverage: np.ndarray) -> np.ndarray:
        """Fitted error at the given Lambda values."""
        return logistic_drop(
            np.log10(coverage), self.low, self.high, self.slope, math.log10(self.inflection)
        )

    def to_frame(self) -> pd.DataFrame:
        q0, q1 = self.quantiles
        rows = [
            ("midpoint", self.midpoint, math.nan, math.nan),
            (f"band_{int(q0 * 100)}_{int(q1 * 100)}", math.nan, *self.band),
            (f"bootstrap_{int(self.level * 100)}", math.nan, *self.interval),
            ("low", self.low, math.nan, math.nan),
            ("high", self.high, math.nan, math.nan),
            ("slope_per_decade", self.slope, math.nan, math.nan),
        ]
        return pd.DataFrame(rows, columns=["quantity", "value", "lower", "upper"])


def logistic_jacobian(x, low, high, slope, mid):
    """Derivatives of :func:`logistic_drop` in its four parameters, (len(x), 4)."""
    s = 1.0 / (1.0 + np.exp(slope * (x - mid)))
    ds = (high - low) * s * (1.0 - s)
    return np.column_stack([1.0 - s, s, -ds * (x - mid), ds * slope])


def refit(x: np.ndarray, y: np.ndarray, start) -> np.ndarray:
    """A bootstrap refit from ``start`` (the fit to all the data): Levenberg-Marquardt
    with the analytic Jacobian, ten times faster than the bounded fit and the same to
    about 1e-6; when it leaves the bounds of :func:`_fit`, that fit instead."""
    try:
        with np.errstate(over="ignore"):  # a trial step may try a huge slope: exp -> inf
            params, _ = curve_fit(
                logistic_drop, x, y, p0=start, jac=logistic_jacobian, method="lm", maxfev=2000
            )
        low, high, slope, mid = params
        inside = -1 <= low <= 2 and -1 <= high <= 2 and 1e-3 <= slope <= 1e3
        if inside and x.min() - 2 <= mid <= x.max() + 2:
            return params
    except RuntimeError:
        pass
    return _fit(x, y, start=start)


def bootstrap_fits(x: np.ndarray, y: np.ndarray, full, exact: bool = False) -> np.ndarray:
    """The logistic fitted to every resample, (B, 4), NaN rows for a resample that does
    not converge: all at once from ``full`` (:func:`batch_refit`), and one by one where
    that fit fails (:func:`refit` when ``exact``, else the bounded fit from the generic
    start, the paper's band's own method). ``x``, ``y`` are (B, n).

    The batched fits match the one-by-one ones to about 1e-5 in log10 Lambda (the
    one-by-one fits' own tolerance), far inside the intervals' Monte Carlo error."""
    fits, ok = batch_refit(x, y, full)
    if not ok.all():  # held by a bound: the bounded fit, all at once
        again = np.flatnonzero(~ok)
        fits[again], ok[again] = batch_refit(x[again], y[again], full, bounded=True)
    for b in np.flatnonzero(~ok):
        try:
            fits[b] = refit(x[b], y[b], full) if exact else _fit(x[b], y[b])
        except RuntimeError:  # a degenerate resample that does not converge
            fits[b] = np.nan
    return fits


def require_coverage_levels(x: np.ndarray, what: str = "access_band") -> None:
    """Refuse (``ConfigError``) a fit to fewer than :data:`MIN_COVERAGE_LEVELS` distinct
    ``x = log10 Lambda`` values."""
    levels = np.unique(x[np.isfinite(x)]).size
    if levels < MIN_COVERAGE_LEVELS:
        raise ConfigError(
            f"{what} needs conditions at {MIN_COVERAGE_LEVELS} or more coverage levels, one "
            f"more than the logistic's 4 parameters (got {levels})"
        )


def _fit(x: np.ndarray, y: np.ndarray, start=None, exact: bool = False) -> np.ndarray:
    """Least-squares logistic; ``exact`` uses the analytic Jacobian (about twice as
    fast; the paper's access band keeps the finite differences it was published with)."""
    if start is None:
        start = [float(np.min(y)), float(np.max(y)), 5.0, float(np.median(x))]
    bounds = ([-1.0, -1.0, 1e-3, x.min() - 2.0], [2.0, 2.0, 1e3, x.max() + 2.0])
    jac = logistic_jacobian if exact else None
    params, _ = curve_fit(logistic_drop, x, y, p0=start, bounds=bounds, maxfev=20000, jac=jac)
    return params


def access_band(
    means: pd.DataFrame,
    quantiles: tuple[float, float] = (0.25, 0.75),
    level: float = 0.95,
    n_boot: int = 1000,
    seed: int = 2026,
    coverage: str = "coverage",
    error: str = "error",
    midpoint_quantile: float = 0.5,
    exact: bool = False,
) -> AccessBand:
    """Fit the access transition to condition means (columns ``coverage``, ``error``).

    Parameters
    ----------
    means : one row per condition
    quantiles : completion fractions of the drop bounding the reported band
    midpoint_quantile : completion fraction reported as the midpoint (0.5: inflection)
    level : confidence level of the bootstrap interval of the midpoint
    n_boot : bootstrap resamples of conditions
    exact : fit with the analytic Jacobian, and refit each resample from the full fit
        (:func:`refit`; faster; the paper's band keeps the fits it was published with)

    Examples
    --------
    >>> from kinetrack.analysis.access import access_band
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/factorial-quick"))
    >>> band = access_band(means, n_boot=200)
    >>> bool(band.band[0] < band.inflection < band.band[1])  # 25-75% of the drop
    True
    >>> band.to_frame().columns.tolist()
    ['quantity', 'value', 'lower', 'upper']
    """
    q0, q1 = quantiles
    if not 0 < q0 < q1 < 1:
        raise ValueError(f"quantiles must satisfy 0 < q0 < q1 < 1 (got {quantiles})")
    if not 0 < midpoint_quantile < 1:
        raise ValueError(f"midpoint_quantile must be > 0 and < 1 (got {midpoint_quantile})")
    shift = math.log(midpoint_quantile / (1 - midpoint_quantile))
    x = np.log10(means[coverage].to_numpy(float))
    y = means[error].to_numpy(float)
    require_coverage_levels(x)
    full = _fit(x, y, exact=exact)
    low, high, slope, mid = full

    def completed(q: float) -> float:  # x where the drop is q complete
        return 10 ** (mid + math.log(q / (1 - q)) / slope)

    rng = np.random.default_rng(seed)
    picks = np.array([rng.integers(0, len(x), len(x)) for _ in range(n_boot)], dtype=np.intp)
    fits = bootstrap_fits(x[picks], y[picks], full, exact)
    mids = fits[:, 3] + shift / fits[:, 2]
    mids = mids[np.isfinite(mids)]
    tail = (1 - level) / 2
    interval = tuple(10 ** np.quantile(mids, [tail, 1 - tail]))
    return AccessBand(
        low,
        high,
        slope,
        completed(midpoint_quantile),
        (completed(q0), completed(q1)),
        interval,
        quantiles,
        level,
        len(x),
        10**mid,
    )


def batch_refit(
    x: np.ndarray, y: np.ndarray, start, iterations: int = 100, bounded: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Fit :func:`logistic_drop` to many resamples at once: ``x``, ``y`` (B, n), every
    fit started from ``start`` (the fit to all the data). Levenberg-Marquardt with the
    analytic Jacobian, in numpy over the resamples still moving (the steps
    :func:`refit` takes one resample at a time, without a Python loop per fit).

    Returns ``(params, ok)``: (B, 4) fitted ``low, high, slope, mid`` and (B,) whether
    the fit converged inside the bounds of :func:`_fit` (the caller refits the others
    one by one). ``bounded``: every step is projected into those bounds (the bounded
    fit's answer where a bound holds it)."""
    batch = x.shape[0]
    params = np.tile(np.asarray(start, dtype=float), (batch, 1))
    lower = np.column_stack([np.full(batch, -1.0), np.full(batch, -1.0),
                             np.full(batch, 1e-3), x.min(axis=1) - 2.0])  # fmt: skip
    upper = np.column_stack([np.full(batch, 2.0), np.full(batch, 2.0),
                             np.full(batch, 1e3), x.max(axis=1) + 2.0])  # fmt: skip
    if bounded:
        params = np.clip(params, lower, upper)
    damping = np.full(batch, 1e-3)
    converged = np.zeros(batch, dtype=bool)
    eye = np.eye(4)

    def residuals(p, xs, ys):
        low, high, slope, mid = (p[:, i, None] for i in range(4))
        with np.errstate(over="ignore", invalid="ignore"):
            s = 1.0 / (1.0 + np.exp(slope * (xs - mid)))
        return low + (high - low) * s - ys, s

    active = np.arange(batch)
    r, s = residuals(params, x, y)
    cost = np.einsum("bn,bn->b", r, r)
    for _ in range(iterations):
        xs, ys, p = x[active], y[active], params[active]
        ra, sa, lam = r[active], s[active], damping[active]
        low, high, slope, mid = (p[:, i, None] for i in range(4))
        ds = (high - low) * sa * (1.0 - sa)
        jac = np.stack([1.0 - sa, sa, -ds * (xs - mid), ds * slope], axis=-1)  # (A, n, 4)
        normal = np.einsum("bni,bnj->bij", jac, jac)
        gradient = np.einsum("bni,bn->bi", jac, ra)
        if bounded:  # a parameter on a bound that the descent pushes out stays there
            held = ((p <= lower[active]) & (gradient > 0)) | ((p >= upper[active]) & (gradient < 0))
            keep = ~held
            normal = normal * (keep[:, :, None] & keep[:, None, :]) + held[:, :, None] * eye
            gradient = np.where(held, 0.0, gradient)
        scale = np.einsum("bii->bi", normal)[:, :, None] * eye
        system = normal + lam[:, None, None] * scale + 1e-12 * eye
        step = -np.linalg.solve(system, gradient[:, :, None])[:, :, 0]
        trial = p + step
        if bounded:
            trial = np.clip(trial, lower[active], upper[active])
            step = trial - p
        r_trial, s_trial = residuals(trial, xs, ys)
        cost_trial = np.einsum("bn,bn->b", r_trial, r_trial)
        better = cost_trial < cost[active]
        gain = cost[active] - cost_trial
        small = np.abs(step).max(axis=1) <= 1e-10 * (1.0 + np.abs(p).max(axis=1))
        settled = (better & (gain <= 1e-12 * (1.0 + cost[active]))) | small | (lam > 1e10)
        moved = active[better]
        params[moved] = trial[better]
        r[moved], s[moved], cost[moved] = r_trial[better], s_trial[better], cost_trial[better]
        damping[active] = np.where(better, lam / 3.0, lam * 2.0)
        converged[active[settled]] = True
        active = active[~settled]
        if active.size == 0:
            break
    low, high, slope, mid = params.T
    xmin, xmax = x.min(axis=1), x.max(axis=1)
    ok = converged & np.isfinite(params).all(axis=1) & np.isfinite(cost)
    ok &= (-1 <= low) & (low <= 2) & (-1 <= high) & (high <= 2)
    ok &= (1e-3 <= slope) & (slope <= 1e3) & (xmin - 2 <= mid) & (mid <= xmax + 2)
    return params, ok
