"""Studies: definitions (catalog), runner, executors and the results store.

Names are imported on first use, so that a worker importing one task module does not pay
for pandas and pyarrow.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from kinetrack._lazy import lazy_names

if TYPE_CHECKING:
    from kinetrack.studies.catalog import get_study, list_studies, reading_variant
    from kinetrack.studies.runner import run_studies, run_study
    from kinetrack.studies.spec import Study, load_study, make_study
    from kinetrack.studies.store import load_contacts, load_results

_HOMES = {
    **dict.fromkeys(("Study", "load_study", "make_study"), "kinetrack.studies.spec"),
    **dict.fromkeys(("get_study", "list_studies", "reading_variant"), "kinetrack.studies.catalog"),
    **dict.fromkeys(("run_study", "run_studies"), "kinetrack.studies.runner"),
    **dict.fromkeys(("load_results", "load_contacts"), "kinetrack.studies.store"),
}

__all__ = list(_HOMES)
__getattr__, __dir__ = lazy_names(__name__, _HOMES)
