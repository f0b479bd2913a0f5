"""Mixed teams (docs/model.md section 14, "Robot groups"): does generalised coverage
Lambda = sum_i pi r_c,i^2 / A still organise the access transition?"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from kinetrack.analysis.access import access_band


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
    means: pd.DataFrame,
    split: str,
    reference: tuple[float, float] | None = None,
    n_boot: int = 1000,
    seed: int = 2026,
) -> pd.DataFrame:
    """The access band fitted separately for each value of ``split``.

    Parameters
    ----------
    means : condition means with ``coverage``, ``error`` and the ``split`` column
    split : the column that names a team's composition (e.g. ``count_relays``)
    reference : the homogeneous band's bootstrap interval of the midpoint (low, high)

    Returns
    -------
    One row per split: ``midpoint``, ``interval_low``/``_high`` (bootstrap 95%),
    ``band_low``/``_high`` (25-75% of the drop), ``conditions``; with a reference,
    ``overlaps_reference`` (the two intervals overlap) and ``midpoint_ratio`` (midpoint
    over the reference interval's centre in log Lambda).
    """
    rows = []
    for value, part in means.groupby(split, sort=True):
        band = access_band(part, n_boot=n_boot, seed=seed)
        rows.append(
            {
                split: value,
                "midpoint": band.midpoint,
                "interval_low": band.interval[0],
                "interval_high": band.interval[1],
                "band_low": band.band[0],
                "band_high": band.band[1],
                "conditions": band.n_conditions,
            }
        )
    table = pd.DataFrame(rows)
    if reference is not None:
        low, high = reference
        table["overlaps_reference"] = (table["interval_low"] <= high) & (
            table["interval_high"] >= low
        )
        table["midpoint_ratio"] = table["midpoint"] / np.sqrt(low * high)
    return table
