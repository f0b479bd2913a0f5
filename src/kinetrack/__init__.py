"""kinetrack: encounter-based information propagation in multi-robot target tracking."""

from importlib.metadata import PackageNotFoundError, version

from kinetrack.config import ConfigError, Scenario, load_scenario, make_scenario
from kinetrack.engine.simulate import RunResult, simulate, simulate_run

try:
    __version__ = version("kinetrack")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "ConfigError",
    "RunResult",
    "Scenario",
    "__version__",
    "load_results",
    "load_scenario",
    "make_scenario",
    "simulate",
    "simulate_run",
]


def __getattr__(name: str):
    # load_results needs pandas and pyarrow: imported on first use, not with the engine.
    if name == "load_results":
        from kinetrack.studies.store import load_results

        return load_results
    raise AttributeError(f"module 'kinetrack' has no attribute {name!r}")
