"""Studies: definitions (catalog), runner, executors and the results store."""

from kinetrack.studies.catalog import get_study, list_studies
from kinetrack.studies.runner import run_study
from kinetrack.studies.spec import Study, load_study, make_study
from kinetrack.studies.store import load_results

__all__ = [
    "Study",
    "condition_means",
    "get_study",
    "list_studies",
    "load_results",
    "load_study",
    "make_study",
    "run_study",
]


def condition_means(table, by=("condition", "protocol")):
    """Condition means of a run table (see :func:`kinetrack.analysis.tables.condition_means`)."""
    from kinetrack.analysis.tables import condition_means as means

    return means(table, by=by)
