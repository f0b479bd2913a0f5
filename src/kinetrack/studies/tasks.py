"""A study task and the function workers run: kept light (no pandas, no pyarrow, and the
engine only when a task runs), so a freshly spawned worker imports only the engine, and a
process that plans tasks (or finds none left) never loads numba."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

from kinetrack.config import Scenario


def run_id(condition: int, protocol: str, replicate: int) -> str:
    """Identifier of one run within a study."""
    return f"{condition}/{protocol}/{replicate}"


def design_coverage(study, ids) -> tuple[int, int]:
    """How many distinct ``ids`` are runs of ``study``'s design, and how many are not
    (runs of another definition: a store whose ``study.json`` was edited)."""
    protocols = set(study.protocols)
    inside, outside = 0, 0
    for text in set(ids):
        condition, _, rest = str(text).partition("/")
        protocol, _, replicate = rest.rpartition("/")
        ok = condition.isdigit() and replicate.isdigit() and protocol in protocols
        ok = ok and int(condition) < study.n_conditions and int(replicate) < study.replicates
        inside, outside = (inside + 1, outside) if ok else (inside, outside + 1)
    return inside, outside


@dataclass(frozen=True)
class Task:
    """Pending runs of one condition: ``(protocol, replicate)`` pairs."""

    study_name: str
    seed: int
    condition: int
    group: str
    scenario: Scenario
    runs: tuple[tuple[str, int], ...]
    contacts: bool = False
    seed_condition: int | None = None  # the condition whose draws these runs use
    readings: tuple[tuple[str, str], ...] = ()
    """(study, prior) pairs: the runs of studies that differ from this one only in their
    robots' prior, taken from the same simulations (``scenario``'s robots then start
    uninformed); empty: the runs of ``study_name`` alone."""


def run_task(task: Task) -> list[dict[str, Any]]:
    """Simulate a task's runs and return their records (executed on a worker); with
    ``contacts``, each record carries its contact log under ``"_contacts"`` for the store.

    The task's runs of one replicate (its protocols, which follow one another) share
    their draws (:func:`~kinetrack.engine.simulate.simulate_protocols`). With
    ``readings``, each simulation is measured under every prior they name, and gives a
    record to each of their studies."""
    from kinetrack._version import __version__
    from kinetrack.engine.simulate import run_record, simulate_protocols

    records = []
    readings = task.readings or ((task.study_name, task.scenario.prior),)
    priors = [prior for _, prior in readings if prior != task.scenario.prior]
    simulated: dict[str, Any] = {}  # one per protocol: the task's runs share its plan
    scenarios: dict[tuple[str, str], Any] = {}  # and what each prior's records say
    seed_condition = task.condition if task.seed_condition is None else task.seed_condition
    for replicate, runs in itertools.groupby(task.runs, key=lambda run: run[1]):
        protocols = [protocol for protocol, _ in runs]
        for protocol in protocols:
            if protocol not in simulated:
                simulated[protocol] = task.scenario.replace(protocol=protocol)
            for _, prior in readings:
                if (protocol, prior) not in scenarios:
                    same = prior == task.scenario.prior
                    scenarios[protocol, prior] = (
                        simulated[protocol] if same else simulated[protocol].replace(prior=prior)
                    )
        variants = [simulated[protocol] for protocol in protocols]
        results = simulate_protocols(
            variants, task.seed, seed_condition, replicate, task.contacts, priors
        )
        for protocol, result in zip(protocols, results, strict=True):
            for study, prior in readings:
                metrics = result.priors[prior] if prior in priors else result.metrics
                record = run_record(
                    scenarios[protocol, prior],
                    task.seed,
                    task.condition,
                    replicate,
                    metrics,
                    task.seed_condition,
                    run_id=run_id(task.condition, protocol, replicate),
                    study=study,
                    group=task.group,
                )
                record["kinetrack_version"] = __version__
                if task.contacts:
                    record["_contacts"] = result.contacts.assign(run_id=record["run_id"])
                records.append(record)
    return records
