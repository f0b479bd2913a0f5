"""A study task and the function workers run: kept light (no pandas, no pyarrow), so a
freshly spawned worker imports only the engine."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from kinetrack.config import Scenario
from kinetrack.engine.simulate import run_record, simulate_run


def run_id(condition: int, protocol: str, replicate: int) -> str:
    """Identifier of one run within a study."""
    return f"{condition}/{protocol}/{replicate}"


@dataclass(frozen=True)
class Task:
    """Pending runs of one condition: ``(protocol, replicate)`` pairs."""

    study_name: str
    seed: int
    condition: int
    group: str
    scenario: Scenario
    runs: tuple[tuple[str, int], ...]


def run_task(task: Task) -> list[dict[str, Any]]:
    """Simulate a task's runs and return their records (executed on a worker)."""
    from kinetrack import __version__

    records = []
    for protocol, replicate in task.runs:
        scenario = task.scenario.replace(protocol=protocol)
        metrics = simulate_run(scenario, task.seed, task.condition, replicate).metrics
        record = run_record(
            scenario,
            task.seed,
            task.condition,
            replicate,
            metrics,
            run_id=run_id(task.condition, protocol, replicate),
            study=task.study_name,
            group=task.group,
        )
        records.append({**record, "kinetrack_version": __version__})
    return records
