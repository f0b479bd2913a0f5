"""A smooth monotone fit of a run metric against a design parameter, where it crosses a
target, and how sure that crossing is (docs/model.md section 12, "Inverse design").

The verbs take a tidy table with one row per run: ``value`` (the parameter), ``replicate``
(the seed key, shared by every value: common seeds) and a metric column. The fit is a
power law, ``log statistic = a + b log value``, by least squares over the values near
the crossing weighted by their runs, with the slope ``b`` held to the physics' sign (a
larger team never does worse), so noise cannot make the fitted curve turn back. The
statistic is the mean of the runs, or a quantile of them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pandas as pd

FLOOR = 1e-9  # a statistic of 0 is taken as this before its logarithm


class PowerFit(NamedTuple):
    """``log statistic = intercept + slope log value`` over ``low..high`` (the values
    fitted); ``slope`` has the sign that ``larger_helps`` allows, or is 0."""

    intercept: float
    slope: float
    low: float
    high: float

    def at(self, value) -> np.ndarray:
        """The fitted statistic at ``value`` (only meaningful inside ``low..high``)."""
        return np.exp(self.intercept + self.slope * np.log(np.asarray(value, float)))


def value_statistic(
    runs: pd.DataFrame, metric: str = "error", quantile: float | None = None
) -> pd.DataFrame:
    """Per value: ``value``, ``runs``, ``statistic`` (the mean of ``metric``, or its
    ``quantile`` over the runs) and ``se`` (the mean's standard error; NaN for a quantile).

    Examples
    --------
    >>> import pandas as pd
    >>> from kinetrack.analysis.monotone import value_statistic
    >>> runs = pd.DataFrame({"value": [1, 1, 2, 2], "replicate": [0, 1, 0, 1],
    ...                      "error": [0.4, 0.6, 0.2, 0.4]})
    >>> value_statistic(runs)["statistic"].round(3).tolist()
    [0.5, 0.3]
    """
    grouped = runs.groupby("value")[metric]
    if quantile is None:
        statistic = grouped.mean()
        se = grouped.std(ddof=1) / np.sqrt(grouped.count())
    else:
        statistic = grouped.quantile(quantile)
        se = statistic * np.nan
    return pd.DataFrame(
        {
            "value": statistic.index.to_numpy(float),
            "runs": grouped.count().to_numpy(),
            "statistic": statistic.to_numpy(float),
            "se": se.to_numpy(float),
        }
    )


def power_fit(
    values: np.ndarray, statistic: np.ndarray, runs: np.ndarray, larger_helps: bool
) -> PowerFit:
    """Weighted least squares of ``log statistic`` on ``log value`` (weights ``runs``),
    the slope held to <= 0 when ``larger_helps`` (>= 0 otherwise).

    Examples
    --------
    >>> import numpy as np
    >>> from kinetrack.analysis.monotone import power_fit
    >>> fit = power_fit(np.array([10.0, 20.0, 40.0]), np.array([0.4, 0.2, 0.1]),
    ...                 np.array([5, 5, 5]), larger_helps=True)
    >>> round(fit.slope, 6), round(float(fit.at(20.0)), 6)
    (-1.0, 0.2)
    """
    x = np.log(np.asarray(values, float))
    y = np.log(np.maximum(np.asarray(statistic, float), FLOOR))
    w = np.asarray(runs, float)
    mean_x, mean_y = np.average(x, weights=w), np.average(y, weights=w)
    spread = np.sum(w * (x - mean_x) ** 2)
    slope = float(np.sum(w * (x - mean_x) * (y - mean_y)) / spread) if spread > 0 else 0.0
    if (slope > 0) if larger_helps else (slope < 0):
        slope = 0.0  # the data run against the physics here: a flat fit
    return PowerFit(float(mean_y - slope * mean_x), slope, float(np.min(values)),
                    float(np.max(values)))  # fmt: skip


def crossing(fit: PowerFit, target: float, larger_helps: bool) -> float:
    """Where the fit equals ``target``: the smallest value meeting it (largest when a
    larger value hurts). ``-inf`` (``inf``) when the fit meets it everywhere below (above)
    the values fitted, i.e. the answer lies beyond the least helpful value fitted;
    ``nan`` when it meets it nowhere in reach (beyond the most helpful value, or a flat
    fit above the target). A crossing outside the values fitted is not extrapolated.

    Examples
    --------
    >>> from kinetrack.analysis.monotone import PowerFit, crossing
    >>> import math
    >>> round(crossing(PowerFit(math.log(4.0), -1.0, 10.0, 40.0), 0.2, True), 6)
    20.0
    """
    log_target = math.log(target)
    if fit.slope == 0.0:
        if fit.intercept <= log_target:
            return -math.inf if larger_helps else math.inf
        return math.nan
    value = math.exp((log_target - fit.intercept) / fit.slope)
    if value < fit.low:
        return -math.inf if larger_helps else math.nan
    if value > fit.high:
        return math.nan if larger_helps else math.inf
    return value


def bootstrap_crossings(
    runs: pd.DataFrame,
    target: float,
    larger_helps: bool,
    *,
    metric: str = "error",
    quantile: float | None = None,
    draws: int = 400,
    seed: int = 0,
) -> np.ndarray:
    """Crossings of :func:`power_fit` on ``draws`` resamples of the replicates.

    Replicates are resampled as whole seed keys (a key drawn twice counts twice at every
    value that ran it), which keeps the pairing of common seeds. Returns (draws,) values,
    with the infinities and NaN of :func:`crossing`.

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from kinetrack.analysis.monotone import bootstrap_crossings
    >>> rng = np.random.default_rng(0)
    >>> values = np.repeat([10.0, 20.0, 30.0, 40.0], 50)
    >>> runs = pd.DataFrame({"value": values, "replicate": np.tile(np.arange(50), 4),
    ...                      "error": 3.0 / values + rng.normal(0, 0.02, values.size)})
    >>> low, high = np.percentile(bootstrap_crossings(runs, 0.1, True, draws=200), [5, 95])
    >>> bool(low < 30.0 < high)
    True
    """
    replicates = np.sort(runs["replicate"].unique())
    position = np.searchsorted(replicates, runs["replicate"].to_numpy())
    values = np.sort(runs["value"].unique())
    column = np.searchsorted(values, runs["value"].to_numpy())
    matrix = np.full((replicates.size, values.size), np.nan)
    matrix[position, column] = runs[metric].to_numpy(float)
    rng = np.random.default_rng([int(seed), 0x6D6F6E6F])
    out = np.empty(draws)
    for b in range(draws):
        drawn = matrix[rng.integers(0, replicates.size, replicates.size)]
        counts = (~np.isnan(drawn)).sum(axis=0)
        keep = counts > 0
        if quantile is None:
            statistic = np.nansum(drawn[:, keep], axis=0) / counts[keep]
        else:
            statistic = np.nanquantile(drawn[:, keep], quantile, axis=0)
        fit = power_fit(values[keep], statistic, counts[keep], larger_helps)
        out[b] = crossing(fit, target, larger_helps)
    return out
