"""kinetrack: encounter-based information propagation in multi-robot target tracking.

Every name loads its module on first use (the engine needs numba, the store pandas), so
``import kinetrack`` and the command line start quickly.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from kinetrack._lazy import lazy_names
from kinetrack._version import __version__

if TYPE_CHECKING:
    from kinetrack.config import ConfigError, RobotGroup, Scenario, load_scenario, make_scenario
    from kinetrack.engine.simulate import (
        Replay,
        RunResult,
        iterate_run,
        replay_run,
        simulate,
        simulate_protocols,
        simulate_run,
    )
    from kinetrack.studies.store import load_results

_HOMES = {
    **dict.fromkeys(
        ("ConfigError", "RobotGroup", "Scenario", "load_scenario", "make_scenario"),
        "kinetrack.config",
    ),
    **dict.fromkeys(
        (
            "Replay",
            "RunResult",
            "iterate_run",
            "replay_run",
            "simulate",
            "simulate_protocols",
            "simulate_run",
        ),
        "kinetrack.engine.simulate",
    ),
    "load_results": "kinetrack.studies.store",
}

__all__ = ["__version__", *_HOMES]
__getattr__, __dir__ = lazy_names(__name__, _HOMES)
