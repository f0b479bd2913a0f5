"""Studies: definitions (catalog), runner, executors and the results store.

Names are imported on first use, so that a worker importing one task module does not pay
for pandas and pyarrow.
"""

from __future__ import annotations

from importlib import import_module

_EXPORTS = {
    "Study": "kinetrack.studies.spec",
    "load_study": "kinetrack.studies.spec",
    "make_study": "kinetrack.studies.spec",
    "get_study": "kinetrack.studies.catalog",
    "list_studies": "kinetrack.studies.catalog",
    "run_study": "kinetrack.studies.runner",
    "load_results": "kinetrack.studies.store",
}

__all__ = [*_EXPORTS, "condition_means"]


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'kinetrack.studies' has no attribute {name!r}")


def condition_means(table, by=("condition", "protocol")):
    """Condition means of a run table (see :func:`kinetrack.analysis.tables.condition_means`)."""
    from kinetrack.analysis.tables import condition_means as means

    return means(table, by=by)
