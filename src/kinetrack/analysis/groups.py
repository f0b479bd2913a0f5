"""Mixed teams (docs/model.md section 14, "Robot groups"): does generalised coverage
Lambda = sum_i pi r_c,i^2 / A still organise the access transition?"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pandas as pd
from scipy.optimize import OptimizeWarning

from kinetrack.analysis.access import _fit, bootstrap_fits, require_coverage_levels


def group_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """``count_<group>`` columns (robots per named group, 0 where a run lacks the group)
    from the runs' ``groups`` JSON; a run without groups counts as one group ``team``."""
    rows = []
    for text in runs.get("groups", pd.Series([None] * len(runs), index=runs.index)):
        if isinstance(text, str) and text:
            rows.append({f"count_{g['name']}": g["count"] for g in json.loads(text)})
        else:
            rows.append({"count_team": np.nan})
    counts = pd.DataFrame(rows, index=runs.index).fillna(0).astype(int)
    return runs.join(counts)


def split_access_bands(
    runs: pd.DataFrame,
    split: str,
    reference: tuple[float, float] | None = None,
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 2026,
) -> pd.DataFrame:
    """The access band fitted separately for each value of ``split``.

    A split has few coverage levels, so its interval resamples replicates within each
    condition (the design stays fixed) rather than conditions: each resample refits the
    logistic of :func:`~kinetrack.analysis.access.access_band` to the resampled means.

    Parameters
    ----------
    runs : run table with ``condition``, ``coverage``, ``error`` and the ``split`` column
    split : the column that names a team's composition (e.g. ``count_relays``)
    reference : the homogeneous band's bootstrap interval of the midpoint (low, high)

    Returns
    -------
    One row per split: ``midpoint`` (the inflection), ``interval_low``/``_high``
    (bootstrap), ``band_low``/``_high`` (25-75% of the drop), ``conditions``; with a
    reference, ``overlaps_reference`` (the intervals overlap) and ``midpoint_ratio``
    (midpoint over the reference interval's geometric centre).
    """
    rng = np.random.default_rng(seed)
    tail = (1 - level) / 2
    rows = []
    with warnings.catch_warnings():  # few levels: curve_fit's covariance is not used here
        warnings.simplefilter("ignore", OptimizeWarning)
        for value, part in runs.groupby(split, sort=True):
            rows.append(_split_band(part, split, value, n_boot, tail, rng))
    table = pd.DataFrame(rows)
    if reference is not None:
        low, high = reference
        table["overlaps_reference"] = (table["interval_low"] <= high) & (
            table["interval_high"] >= low
        )
        table["midpoint_ratio"] = table["midpoint"] / np.sqrt(low * high)
    return table


def _split_band(part, split, value, n_boot, tail, rng) -> dict:
    """One split's logistic fit and its replicate-bootstrap interval."""
    means = part.groupby("condition")[["coverage", "error"]].mean()
    x = np.log10(means["coverage"].to_numpy(float))
    errors = [g["error"].to_numpy(float) for _, g in part.groupby("condition")]
    require_coverage_levels(x, f"the access band of {split} = {value}")
    full = _fit(x, means["error"].to_numpy(float))
    resampled = np.array(
        [[e[rng.integers(0, len(e), len(e))].mean() for e in errors] for _ in range(n_boot)]
    ).reshape(n_boot, len(errors))
    fits = bootstrap_fits(np.broadcast_to(x, resampled.shape).copy(), resampled, full, True)
    mids = fits[np.isfinite(fits[:, 3]), 3]
    low, high = 10 ** np.quantile(mids, [tail, 1 - tail]) if mids.size else (np.nan, np.nan)
    slope, mid = full[2], full[3]
    return {
        split: value,
        "midpoint": 10**mid,
        "interval_low": float(low),
        "interval_high": float(high),
        "band_low": 10 ** (mid + np.log(1 / 3) / slope),
        "band_high": 10 ** (mid + np.log(3) / slope),
        "conditions": len(means),
    }
