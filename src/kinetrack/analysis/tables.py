"""Tidy-table helpers shared by the analyses."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from kinetrack.config import FIELD_NAMES
from kinetrack.metric_names import METRIC_NAMES, metric_columns, metric_unit

SUMMARY_COLUMNS = (
    "group",
    "condition",
    "protocol",
    "n_robots",
    "arena_side",
    "comm_radius",
    "target_speed",
    "coverage",
    "staleness",
    "error",
    "error_se",
    "aoi",
)
"""The columns of a sweep's condition means in the report (and of any other study's,
where it has them)."""


def condition_means(
    table: pd.DataFrame,
    by: Sequence[str] = ("condition", "protocol"),
    metrics: Sequence[str] = METRIC_NAMES,
) -> pd.DataFrame:
    """One row per group of ``by``: parameters, metric means, ``<metric>_se`` and ``runs``.

    Parameters are taken from the group's first row (constant within a condition);
    ``<metric>_se`` is the standard error of the mean over the group's runs.

    Examples
    --------
    >>> from kinetrack.analysis.tables import condition_means
    >>> from kinetrack.studies import load_results
    >>> means = condition_means(load_results("report/store/coverage-sweep-quick"))
    >>> len(means), means["runs"].unique().tolist()  # 10 conditions x 3 protocols
    (30, [2])
    >>> {"error", "error_se", "aoi", "aoi_se"} <= set(means.columns)
    True
    """
    by = [c for c in by if c in table]
    keep = [c for c in ("study", "group", *FIELD_NAMES) if c in table and c not in by]
    grouped = table.groupby(by, sort=True)
    out = grouped[keep].first()
    present = [m for m in metrics if m in table]
    means = grouped[present].mean()
    counts = grouped[present].count()
    ses = grouped[present].std(ddof=1) / np.sqrt(counts)
    out = out.join(means).join(ses.add_suffix("_se"))
    out["runs"] = grouped.size()
    return out.reset_index()


def replicate_summary(records: pd.DataFrame) -> dict[str, dict[str, float | str | None]]:
    """Per-metric ``{"mean", "se", "unit"}`` over replicate rows (with the per-group and
    per-target columns a run has); the standard error is None for a single run and a value
    over no runs is None (JSON-safe)."""

    def finite(value: float) -> float | None:
        return value if math.isfinite(value) else None

    names = metric_columns(list(records.columns))
    values = records[names].astype(float)  # one pass per statistic, for thousands of columns
    counts, means, spreads = values.count(), values.mean(), values.std(ddof=1)
    out: dict[str, dict[str, float | str | None]] = {}
    for name in names:
        count = int(counts[name])
        mean = float(means[name]) if count else math.nan
        se = float(spreads[name] / math.sqrt(count)) if count > 1 else math.nan
        out[name] = {"mean": finite(mean), "se": finite(se), "unit": metric_unit(name)}
    return out
