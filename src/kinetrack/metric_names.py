"""The metrics a run records (docs/model.md section 6): their names, units and breakdown
columns. Kept apart from the measurement kernels (:mod:`kinetrack.metrics`), so the
analyses and the report read them without loading numba."""

from __future__ import annotations

METRIC_UNITS: dict[str, str] = {
    "error": "d_max",
    "error_informed": "d_max",
    "aoi": "s",
    "aoi_informed": "s",
    "informed_fraction": "1",
    "fresh_fraction": "1",
    "neighbors": "robots",
    "encounter_rate": "1/s",
    "pair_encounter_rate": "1/s",
    "coverage": "1",
    "staleness": "1",
    "hops_mean": "hops",
    "relayed_fraction": "1",
    "alive_fraction": "1",
    "onsets": "onsets",
}
"""Every metric of a run and its unit ("1": dimensionless; d_max: fractions of the arena
diagonal), in record order. The CLI, its JSON output and the report all read this table.
Runs with groups or several targets add ``<metric>_<group>`` and ``<metric>_target_<k>``
columns (see :func:`summarize`)."""
METRIC_NAMES: tuple[str, ...] = tuple(name for name in METRIC_UNITS if name != "onsets")
"""The summary metrics (``onsets``, a raw count behind the rates, is recorded but not
summarised)."""
SERIES_NAMES: tuple[str, ...] = ("aoi", "error", "informed_fraction")
GROUP_METRICS: tuple[str, ...] = ("error", "aoi", "informed_fraction")


def metric_unit(name: str) -> str:
    """Unit of a metric column, including ``<metric>_<group>`` and ``<metric>_target_<k>``
    breakdown columns (which take their metric's unit)."""
    if name in METRIC_UNITS:
        return METRIC_UNITS[name]
    for metric in sorted(GROUP_METRICS, key=len, reverse=True):
        if name.startswith(metric + "_"):
            return METRIC_UNITS[metric]
    raise KeyError(name)


def metric_columns(columns) -> list[str]:
    """The summary metrics among ``columns``, then their breakdown columns, in order."""
    given = set(columns)
    names = [c for c in METRIC_NAMES if c in given]
    seen = set(names)  # a set: a run with many targets has thousands of columns
    prefixes = tuple(metric + "_" for metric in GROUP_METRICS)
    for column in columns:
        if column in METRIC_UNITS or column in seen:
            continue
        if column.startswith(prefixes):
            names.append(column)
            seen.add(column)
    return names
