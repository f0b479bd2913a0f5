"""Public entry points of the engine: validate, draw, dispatch to the kernel, summarize."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

import numpy as np

from kinetrack.codes import PRIORS
from kinetrack.config import (
    ConfigError,
    Scenario,
    check_seed,
    make_scenario,
    require_count,
)
from kinetrack.engine.plan import (  # noqa: F401  (grid_shape: public here too)
    check_simulation,
    grid_shape,
    motion_replayable,
    plan_run,
    priors_alongside,
    run_bytes,
)
from kinetrack.engine.run import (  # noqa: F401  (EngineError: public here too)
    ContactLogFull,
    EngineError,
    Replay,
    Run,
    RunStart,
    contact_capacity,
    draw_start,
)
from kinetrack.memory import NOISE_DRAWS_PER_BLOCK, require_memory
from kinetrack.metric_names import SERIES_NAMES
from kinetrack.metrics import ACC_ONSETS, ACC_PAIRS
from kinetrack.random import RunStreams, seed_key

DRAWS_PER_BLOCK = NOISE_DRAWS_PER_BLOCK  # one source: the memory estimate counts the same blocks
DEFAULT_SEED = 2026


@dataclass(frozen=True)
class RunResult:
    """One run's metrics and what else it was asked for.

    ``metrics`` maps docs/model.md section 6 names to values; ``series`` is (steps, 3): team
    AoI [s], team error [d_max] and informed fraction after each step, or ``None``;
    ``contacts`` the contact log (:meth:`Run.contact_table`) or ``None``; ``hop_counts``
    (steps + 1,) the informed robot-target-steps of the window by hop count, or ``None``;
    ``priors`` the metrics under each prior measured alongside, by prior
    (:func:`simulate_protocols`), or ``None``.

    Examples
    --------
    >>> from kinetrack import make_scenario, simulate_run
    >>> result = simulate_run(make_scenario(duration=20.0), seed=1, series=True)
    >>> result.series.shape  # 200 steps: team AoI, error, informed fraction
    (200, 3)
    >>> result.contacts is None
    True
    """

    metrics: dict[str, float]
    series: np.ndarray | None
    contacts: pd.DataFrame | None = None
    hop_counts: np.ndarray | None = None
    priors: dict[str, dict[str, float]] | None = None


def replay_run(
    scenario: Scenario, replay: Replay, seed: int = DEFAULT_SEED, series: bool = False
) -> RunResult:
    """Sensing, exchange and metrics (docs/model.md sections 3 to 6) over logged motion.

    ``replay`` gives every robot's and the target's position at each of the scenario's
    ``n_steps + 1`` times; the scenario gives the radii, protocol and estimator. Its
    motion fields are not used. ``kinetrack tracks`` builds both from a log.

    Examples
    --------
    Two robots parked 8 m apart while the target passes the first one:

    >>> import numpy as np
    >>> from kinetrack import Replay, make_scenario, replay_run
    >>> scenario = make_scenario(n_robots=2, duration=10.0, target_speed=1.0)
    >>> t = np.arange(scenario.n_steps + 1) * scenario.dt
    >>> robots = np.broadcast_to([[50.0, 50.0], [58.0, 50.0]], (t.size, 2, 2))
    >>> target = np.column_stack([45.0 + t, np.full(t.size, 50.0)])
    >>> velocity = np.tile([1.0, 0.0], (t.size, 1))
    >>> result = replay_run(scenario, Replay(robots, target, velocity))
    >>> bool(result.metrics["informed_fraction"] > 0.9)  # the first robot tells the second
    True
    """
    run = Run(scenario, seed, 0, 0, series, replay=replay)
    run.advance(scenario.n_steps)
    return RunResult(run.metrics(), run.series if series else None)


def simulate_run(
    scenario: Scenario,
    seed: int = DEFAULT_SEED,
    condition: int = 0,
    replicate: int = 0,
    series: bool = False,
    contacts: bool = False,
    hop_counts: bool = False,
) -> RunResult:
    """Simulate one run ``(condition, replicate)`` of a study with seed ``seed``.

    Parameters
    ----------
    scenario : a validated :class:`~kinetrack.config.Scenario`
    seed, condition, replicate : the run's seed key (docs/model.md section 8)
    series : also return the per-step team AoI, error and informed fraction
    contacts : also return the contact log (robots ``i < j``, ``start``, ``end`` [s])
    hop_counts : also return the window's hop-count distribution

    Examples
    --------
    >>> from kinetrack import make_scenario, simulate_run
    >>> result = simulate_run(make_scenario(n_robots=20, duration=50.0), seed=1)
    >>> round(result.metrics["coverage"], 4)  # Lambda = N pi r_c^2 / L^2
    0.6283
    >>> bool(0.0 <= result.metrics["error"] <= 1.0)
    True
    """

    _check_run(seed, condition, replicate, series=series, contacts=contacts, hop_counts=hop_counts)
    return _simulate(scenario, seed, condition, replicate, series, contacts, hop_counts, None)[0]


def simulate_protocols(
    scenarios: Sequence[Scenario],
    seed: int = DEFAULT_SEED,
    condition: int = 0,
    replicate: int = 0,
    contacts: bool = False,
    priors: Sequence[str] = (),
) -> list[RunResult]:
    """:func:`simulate_run` of run ``(condition, replicate)`` for each of ``scenarios``,
    which differ only in ``protocol``, drawing what the runs share once; with ``priors``
    (``briefed``, ``uniform``), each run of uninformed robots is also measured under
    those priors (``RunResult.priors``).

    The protocol draws nothing (docs/model.md section 8), so these runs have the same
    targets, the same team at t = 0 and the same heading noise: they are drawn once
    (:class:`~kinetrack.engine.run.RunStart`), and each run steps its own copy. Where
    the robots' paths do not depend on what they know
    (:func:`~kinetrack.engine.plan.motion_replayable`), the first run records them and
    its window's pair and onset counts, and the others replay that motion and take
    those counts. Each result is exactly :func:`simulate_run`'s for its scenario.

    Examples
    --------
    >>> from kinetrack import make_scenario, simulate_protocols, simulate_run
    >>> pairwise = make_scenario(n_robots=20, duration=50.0)
    >>> none = pairwise.replace(protocol="none")
    >>> results = simulate_protocols([none, pairwise], seed=1)
    >>> results[1].metrics == simulate_run(pairwise, seed=1).metrics
    True

    A prior changes what an unsensed robot holds, and nothing else: one run measures
    the same draws under each prior, exactly as a run under it would.

    >>> measured = simulate_protocols([pairwise], seed=1, priors=["briefed"])[0]
    >>> briefed = simulate_run(pairwise.replace(prior="briefed"), seed=1)
    >>> measured.priors["briefed"] == briefed.metrics
    True
    """
    _check_run(seed, condition, replicate, contacts=contacts)
    if isinstance(scenarios, (Scenario, str, bytes)) or not isinstance(scenarios, Sequence):
        raise ConfigError(f"scenarios must be a list of scenarios (got {type(scenarios).__name__})")
    for index, scenario in enumerate(scenarios):
        if not isinstance(scenario, Scenario):
            raise ConfigError(
                f"scenarios[{index}] must be a Scenario (make_scenario; got "
                f"{type(scenario).__name__})"
            )
    priors = _check_priors(scenarios, priors)
    if not scenarios:
        return []
    first = scenarios[0]
    shared = first.model_dump(exclude={"protocol"})
    for index, scenario in enumerate(scenarios[1:], start=1):
        if scenario is not first and scenario.model_dump(exclude={"protocol"}) != shared:
            raise ConfigError(f"scenarios[{index}] must differ from scenarios[0] only in protocol")
    if len(scenarios) == 1:
        return [
            _simulate(
                first, seed, condition, replicate, False, contacts, False, None, priors=priors
            )[0]
        ]
    require_memory(
        "runs sharing their draws", run_bytes(first, shared=True), "use fewer robots or steps"
    )
    start = draw_start(first, RunStreams.for_run(seed, condition, replicate), _block(first))
    replaying = not contacts and motion_replayable(first)
    results = []
    for index, scenario in enumerate(scenarios):
        leading = replaying and index == 0
        result, run = _simulate(
            scenario, seed, condition, replicate, False, contacts, False, start, leading, priors
        )
        if leading:  # the others replay its motion and take its pair counts
            total = run.acc.total
            counts = (float(total[ACC_PAIRS]), float(total[ACC_ONSETS]))
            start = start._replace(motion=run.acc.positions, pair_counts=counts)
        results.append(result)
    return results


def _check_priors(scenarios: Sequence[Scenario], priors: Sequence[str]) -> tuple[str, ...]:
    """``priors`` as a tuple, once each is a known prior other than ``uninformed`` and
    every scenario's runs may be measured under them (:func:`priors_alongside`)."""
    if isinstance(priors, str) or not isinstance(priors, Sequence):
        raise ConfigError(f"priors must be a list of priors (got {priors!r})")
    others = tuple(prior for prior in PRIORS if prior != "uninformed")
    for prior in priors:
        if prior not in others:
            raise ConfigError(f"priors must hold only {', '.join(others)} (got {prior!r})")
    if len(set(priors)) < len(priors):
        raise ConfigError(f"priors must not repeat a prior (got {list(priors)})")
    for index, scenario in enumerate(scenarios if priors else ()):
        reason = priors_alongside(scenario)
        if reason is not None:
            raise ConfigError(f"priors cannot be measured alongside scenarios[{index}]: {reason}")
    return tuple(priors)


def _check_run(seed: int, condition: int, replicate: int, **flags: Any) -> None:
    check_seed(seed)
    require_count("condition", condition, 0)
    require_count("replicate", replicate, 0)
    for name, flag in flags.items():
        if not isinstance(flag, (bool, np.bool_)):
            raise ConfigError(f"{name} must be true or false (got {flag!r})")


def _block(scenario: Scenario) -> int:
    """Steps a run advances at a time: one block of draws (memory stays bounded)."""
    return max(1, DRAWS_PER_BLOCK // scenario.n_robots)


def _simulate(
    scenario: Scenario,
    seed: int,
    condition: int,
    replicate: int,
    series: bool,
    contacts: bool,
    hop_counts: bool,
    start: RunStart | None,
    record_motion: bool = False,
    priors: tuple[str, ...] = (),
) -> tuple[RunResult, Run]:
    """One whole run, and the run itself (its accumulators: the recorded motion), also
    measured under ``priors``."""
    capacity = contact_capacity(scenario) if contacts else 0
    require_memory("one run", run_bytes(scenario, series, capacity), "use fewer robots or steps")
    while True:
        block = _block(scenario)
        try:
            run = Run(
                scenario, seed, condition, replicate, series, None, capacity, hop_counts,
                start, record_motion, priors,
            )  # fmt: skip
            steps = scenario.n_steps
            while run.step < steps:
                run.advance(block)
        except ContactLogFull:  # the draws are the same every time: repeat with room
            capacity *= 4
            require_memory(
                "one run's contact log", run_bytes(scenario, series, capacity), "use fewer robots"
            )
            continue
        result = RunResult(
            run.metrics(),
            run.series if series else None,
            run.contact_table() if contacts else None,
            run.acc.hop_counts.copy() if hop_counts else None,
            run.prior_metrics() if priors else None,
        )
        return result, run


def iterate_run(
    scenario: Scenario,
    seed: int = DEFAULT_SEED,
    condition: int = 0,
    replicate: int = 0,
    series: bool = False,
) -> Iterator[Run]:
    """Yield the run after each step, to watch a run as it goes.

    The state is at ``run.step``: ``run.state.pos`` (N, 2) [m] by robot id, and the
    estimates' stamps and hops; with ``series``, ``run.series[step - 1]`` is the team
    AoI, error and informed fraction. Same draws and results as :func:`simulate_run`.

    Examples
    --------
    >>> from kinetrack import iterate_run, make_scenario
    >>> for run in iterate_run(make_scenario(duration=1.0), seed=1):
    ...     pass
    >>> run.step, run.state.pos.shape
    (10, (40, 2))
    """
    run = Run(scenario, seed, condition, replicate, series=series)
    while run.step < scenario.n_steps:
        run.advance(1)
        yield run


def scenario_record(scenario: Scenario) -> dict[str, Any]:
    """The scenario's parameters as record columns (``tau_fresh`` as actually used)."""
    record = scenario.model_dump()
    record["tau_fresh"] = scenario.fresh_threshold
    # Lists become JSON text, so that every column of a run table holds scalars.
    # Options left unset (no groups, unlimited bandwidth) are left out.
    if record["groups"] is not None:  # a group's failure_rate only where it is set
        for group in record["groups"]:
            if group["failure_rate"] == 0.0:
                del group["failure_rate"]
    for name in ("groups", "rendezvous_point", "bandwidth", "obstacles"):
        value = record.pop(name)
        if value is not None:
            record[name] = value if name == "bandwidth" else json.dumps(value)
    has_map = any(record.get(name) is not None for name in ("obstacles", "map_name", "map_file"))
    for name in ("map_name", "map_file", "map_resolution", "map_seed", "line_of_sight"):
        value = record.pop(name)
        if has_map and value is not None:  # a run without a map keeps its old columns
            record[name] = value
    return record


def run_record(
    scenario: Scenario,
    seed: int,
    condition: int,
    replicate: int,
    metrics: dict[str, float],
    seed_condition: int | None = None,
    **labels: Any,
) -> dict[str, Any]:
    """One run as a table row, the same for :func:`simulate` and study workers: ``labels``
    (``run_id``, ``study``, ``group`` ...), then ``condition``, ``replicate``, ``seed``,
    ``seed_key``, every parameter, every metric. ``seed_condition`` (a study's common
    seeds): the condition whose draws the run used, recorded and keyed when given."""
    record = {
        **labels,
        "condition": condition,
        "replicate": replicate,
        "seed": seed,
    }
    if seed_condition is not None:
        record["seed_condition"] = seed_condition
    draws = condition if seed_condition is None else seed_condition
    return {
        **record,
        "seed_key": seed_key(seed, draws, replicate),
        **scenario_record(scenario),
        **metrics,
    }


def simulate(
    scenario: Scenario | dict | None = None,
    replicates: int = 10,
    seed: int = DEFAULT_SEED,
    *,
    condition: int = 0,
    workers: int | None = None,
    series: bool = False,
    first_replicate: int = 0,
) -> pd.DataFrame | tuple[pd.DataFrame, pd.DataFrame]:
    """Run ``replicates`` independent runs of one scenario.

    Parameters
    ----------
    scenario : Scenario, a dict of fields, or None for the paper's base condition
    replicates : number of runs; replicate r uses seed key ``(seed, condition, r)``, for
        ``r`` from ``first_replicate`` (to add replicates to earlier ones)
    seed : study seed (docs/model.md section 8)
    workers : threads running replicates at once (default: all cores); results do not
        depend on it
    series : also return a long table of per-step series (replicate, step, t, ...)

    Returns
    -------
    records : DataFrame, one row per replicate: parameters, ``seed_key``, metrics,
        ``coverage`` (Lambda) and ``staleness`` (X)
    series : DataFrame, only when ``series`` is true

    Examples
    --------
    >>> import kinetrack
    >>> records = kinetrack.simulate({"n_robots": 20, "duration": 50.0}, replicates=3, seed=1)
    >>> len(records), round(float(records["coverage"].iloc[0]), 3)
    (3, 0.628)
    >>> bool(records["error"].between(0.0, 1.0).all())
    True
    """

    if not isinstance(scenario, Scenario):
        scenario = make_scenario(scenario or {})
    require_count("replicates", replicates)
    require_count("workers", workers)
    check_seed(seed)
    require_count("condition", condition, 0)
    require_count("first_replicate", first_replicate, 0)
    workers = max(1, min(int(workers or os.cpu_count() or 1), replicates))
    check_simulation(scenario, replicates, workers, series)

    def one(index: int) -> RunResult:
        return simulate_run(scenario, seed, condition, first_replicate + index, series)

    if workers == 1:
        results = [one(r) for r in range(replicates)]
    else:
        # The first run compiles (or loads the cache) once, not in every thread. Under
        # NUMBA_DISABLE_JIT the kernel is a plain function, with no signatures.
        compiled = getattr(plan_run(scenario).kernel.function, "signatures", None)
        results = [] if compiled else [one(0)]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            results += list(pool.map(one, range(len(results), replicates)))
    rows = [
        run_record(scenario, seed, condition, first_replicate + r, res.metrics)
        for r, res in enumerate(results)
    ]
    import pandas as pd  # here, not at import: study workers never need it

    records = pd.DataFrame(rows)
    if not series:
        return records
    frames = []
    for r, res in enumerate(results):
        frame = pd.DataFrame(res.series, columns=list(SERIES_NAMES))
        frame.insert(0, "t", np.arange(1, scenario.n_steps + 1) * scenario.dt)
        frame.insert(0, "step", np.arange(1, scenario.n_steps + 1))
        frame.insert(0, "replicate", first_replicate + r)
        frames.append(frame)
    return records, pd.concat(frames, ignore_index=True)
