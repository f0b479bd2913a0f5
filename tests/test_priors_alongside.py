"""One simulation measured under several priors (docs/model.md section 3, ``prior``).

A prior changes what an unsensed robot holds and nothing else: every sensed stamp beats
a prior's 0 and no estimate's -1 alike, and a tie keeps a robot's own. So a run of
uninformed robots, measured also as if each had held a briefed or uniform prior
(``simulate_protocols(..., priors=...)``), must give exactly the metrics of the runs under
those priors; and a study's reading of the prior run beside the study
(``run_studies``) must give exactly the table it gives alone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinetrack.config import ConfigError, make_scenario
from kinetrack.engine.plan import priors_alongside
from kinetrack.engine.simulate import simulate_protocols, simulate_run
from kinetrack.metrics import ACC_SIZE, PRIOR_SUMS, measure_priors, measure_step
from kinetrack.studies import get_study, make_study, reading_variant, run_studies, run_study
from kinetrack.studies.catalog import READING_NAMES, prior_families, quick_variant
from kinetrack.studies.runner import plan_shared_tasks

PRIORS = ["briefed", "uniform"]

CASES = {  # each reaches another kernel, pair search or exchange
    "paper": {},
    "every-pair": {"n_robots": 10, "arena_side": 50.0},
    "by-freshness": {"n_robots": 40, "arena_side": 200.0, "comm_radius": 5.0},
    "cells": {"n_robots": 200, "arena_side": 150.0, "duration": 60.0},
    "flood": {"protocol": "flood"},
    "oracle": {"protocol": "oracle"},
    "none": {"protocol": "none", "arena_side": 200.0},
    "lawnmower": {"robot_motion": "lawnmower", "arena_side": 150.0},
    "noisy": {"obs_noise": 2.0, "comm_radius": 5.0},
    "extrapolating": {"estimator": "constant_velocity", "target_speed": 4.0},
    "lossy": {"link_success": 0.5, "comm_radius": 5.0},
    "map": {"map_name": "cave", "line_of_sight": True},
}


def same(a: dict, b: dict) -> bool:
    """Equal metrics, bit for bit (NaN equal to NaN), with the same names in order."""
    return list(a) == list(b) and all(
        x == y or (math.isnan(x) and math.isnan(y))
        for x, y in zip(a.values(), b.values(), strict=True)
    )


@pytest.mark.parametrize("name", list(CASES))
def test_one_run_measured_under_each_prior_is_the_run_under_it(name):
    scenario = make_scenario({"duration": 120.0, **CASES[name]})
    measured = simulate_protocols([scenario], 11, 3, 2, priors=PRIORS)[0]
    assert same(measured.metrics, simulate_run(scenario, 11, 3, 2).metrics)
    differs = False
    for prior in PRIORS:
        alone = simulate_run(scenario.replace(prior=prior), 11, 3, 2).metrics
        assert same(measured.priors[prior], alone), prior
        differs |= alone["error"] != measured.metrics["error"]
    if name in ("by-freshness", "none", "map"):  # robots left unsensed in the window
        assert differs


def test_protocols_sharing_draws_are_measured_under_each_prior(seed):
    base = make_scenario(duration=60.0, arena_side=150.0)
    scenarios = [base.replace(protocol=p) for p in ("none", "pairwise", "oracle")]
    shared = simulate_protocols(scenarios, seed, 0, 1, priors=["uniform"])
    for scenario, result in zip(scenarios, shared, strict=True):
        alone = simulate_run(scenario.replace(prior="uniform"), seed, 0, 1).metrics
        assert same(result.priors["uniform"], alone)
        assert list(result.priors) == ["uniform"]


@pytest.mark.parametrize("draw", range(6))
def test_measure_priors_sums_what_measure_step_sums_of_the_held_priors(draw):
    """The kernel on synthetic estimates: the sums under a prior are measure_step's of
    the same team holding that prior (stamp 0) wherever the run's robot holds nothing."""
    rng = np.random.default_rng(draw)
    n, steps, side = 17, 30, 80.0
    step = int(rng.integers(1, steps + 1))
    stamp = np.where(rng.random((1, n)) < 0.5, -1, rng.integers(1, step + 1, (1, n)))
    value = rng.uniform(0.0, side, (1, n, 4))
    targets = rng.uniform(0.0, side, (1, steps + 1, 2))
    prior_values = rng.uniform(0.0, side, (2, 1, n, 4))
    estimator = draw % 2  # last and constant_velocity
    by_prior = np.zeros((2, len(PRIOR_SUMS)))
    args = (estimator, side, side * math.sqrt(2.0))
    measure_priors(step, value, stamp, prior_values, targets, *args, 0.1, by_prior)
    for p in range(2):
        held = np.where((stamp >= 0)[..., None], value, prior_values[p])
        total = np.zeros(ACC_SIZE)
        measure_step(
            step, held, np.maximum(stamp, 0), np.zeros((1, n), np.int64), targets, *args, 1.0,
            0.1, 10, total, np.zeros((0, 3)), np.zeros((0, 3)), True, False,
            np.zeros(n, np.int64),
        )  # fmt: skip
        assert by_prior[p].tolist() == total[list(PRIOR_SUMS)].tolist()
    assert by_prior[0, 0] != by_prior[1, 0] or not (stamp < 0).any()


@pytest.mark.parametrize(
    "fields, reason",
    [
        ({"prior": "briefed"}, "start briefed"),
        ({"robot_motion": "rendezvous"}, "rendezvous"),
        ({"n_targets": 2}, "several targets"),
        ({"groups": [{"name": "a", "count": 20}, {"name": "b", "count": 20}]}, "groups"),
        ({"failure_rate": 0.01}, "may fail"),
    ],
)
def test_priors_are_measured_alongside_only_where_exact(fields, reason):
    scenario = make_scenario(duration=5.0, **fields)
    assert reason in priors_alongside(scenario)
    with pytest.raises(ConfigError, match=f"priors cannot be measured alongside.*{reason}"):
        simulate_protocols([scenario], priors=["briefed"])


def test_priors_are_checked():
    scenario = make_scenario(duration=5.0)
    assert priors_alongside(scenario) is None
    with pytest.raises(ConfigError, match="priors must hold only briefed, uniform .got 'flood'"):
        simulate_protocols([scenario], priors=["flood"])
    with pytest.raises(ConfigError, match="priors must hold only .* .got 'uninformed'"):
        simulate_protocols([scenario], priors=["uninformed"])
    with pytest.raises(ConfigError, match="must not repeat"):
        simulate_protocols([scenario], priors=["uniform", "uniform"])
    with pytest.raises(ConfigError, match="priors must be a list"):
        simulate_protocols([scenario], priors="briefed")
    assert simulate_protocols([scenario])[0].priors is None


# ---- studies ---------------------------------------------------------------------------

SPEC = {
    "name": "tiny",
    "seed": 5,
    "replicates": 3,
    "protocols": ["none", "pairwise"],
    "base": {"duration": 40.0, "arena_side": 120.0},
    # rendezvous robots steer by what they know: those conditions are not shared
    "grid": {"n_robots": [8, 30], "robot_motion": ["crw", "rendezvous"]},
}


@pytest.fixture(scope="module")
def family():
    host = make_study(SPEC)
    return [host, reading_variant(host, "briefed"), reading_variant(host, "uniform")]


def test_shared_tasks_measure_each_study_still_missing_a_run(family):
    dones = [set(), {"0/none/0", "0/pairwise/0"}, set()]
    tasks = list(plan_shared_tasks(family, dones))
    shared = [t for t in tasks if t.readings]
    assert {t.condition for t in shared} == {0, 2}  # the crw conditions
    names = [study.name for study in family]
    wanted = {}
    for task in tasks:
        studies = [s for s, _ in task.readings] or [task.study_name]
        for protocol, replicate in task.runs:
            for study in studies:
                wanted.setdefault(study, set()).add(f"{task.condition}/{protocol}/{replicate}")
    for study, done in zip(family, dones, strict=True):
        assert (
            wanted[study.name]
            == {f"{c}/{p}/{r}" for c in range(4) for p in study.protocols for r in range(3)} - done
        )
    first = next(t for t in shared if t.condition == 0)
    assert [s for s, _ in first.readings] in (names, [names[0], names[2]])
    assert all(t.scenario.prior == "uninformed" for t in shared)


def test_studies_run_together_give_the_tables_they_give_alone(family, tmp_path):
    alone = [
        run_study(study, tmp_path / "alone" / study.name, workers=1, progress=False)
        for study in family
    ]
    stores = [tmp_path / "together" / study.name for study in family]
    # the briefed reading is half done, as if interrupted: its store keeps those runs
    run_study(family[1], stores[1], workers=1, progress=False, batch_size=4)
    parts = sorted((stores[1] / "parts").glob("part-*.parquet"))
    for path in [*parts[::2], stores[1] / "results.parquet"]:
        path.unlink()
    kept = {path.name: path.stat().st_mtime_ns for path in parts[1::2]}
    together = run_studies(family, stores, workers=1, progress=False)
    for table, reference in zip(together, alone, strict=True):
        pd_equal(table, reference)
    for name, stamp in kept.items():
        assert (stores[1] / "parts" / name).stat().st_mtime_ns == stamp
    again = run_studies(family, stores, workers=1, progress=False)  # complete: nothing runs
    for table, reference in zip(again, alone, strict=True):
        pd_equal(table, reference)


def test_a_study_resumed_beside_its_readings_keeps_its_runs(family, tmp_path):
    stores = [tmp_path / study.name for study in family]
    host_table = run_study(family[0], stores[0], workers=1, progress=False)
    parts = sorted((stores[0] / "parts").iterdir())
    tables = run_studies(family, stores, workers=1, progress=False)
    assert sorted((stores[0] / "parts").iterdir()) == parts  # nothing new for the host
    pd_equal(tables[0], host_table)
    briefed = run_study(family[1], tmp_path / "alone", workers=1, progress=False)
    pd_equal(tables[1], briefed)


def test_studies_run_together_are_refused_with_one_message(family, tmp_path):
    with pytest.raises(ConfigError, match="outs must name one store per study .got 1 for 3"):
        run_studies(family, [tmp_path / "a"], workers=1, progress=False)
    assert run_studies([], []) == []
    with pytest.raises(ConfigError, match="different names and stores"):
        run_studies([family[0], family[0]], [tmp_path / "a", tmp_path / "b"], workers=1)


def pd_equal(table, reference) -> None:
    import pandas as pd

    pd.testing.assert_frame_equal(table.reset_index(drop=True), reference.reset_index(drop=True))


def test_readings_of_the_prior_run_with_the_study_they_read():
    """reproduce --extended groups the factorial and its lawnmower twin with their
    briefed and uniform readings (not flood, another protocol), quick or not."""
    factorial, lawnmower = get_study("factorial"), get_study("factorial-lawnmower")
    studies = [factorial, lawnmower, get_study("geometry")] + [
        reading_variant(study, reading)
        for study in (factorial, lawnmower)
        for reading in READING_NAMES
    ]
    expected = [
        ["factorial", "factorial-briefed", "factorial-uniform"],
        ["factorial-lawnmower", "factorial-lawnmower-briefed", "factorial-lawnmower-uniform"],
        ["geometry"],
        ["factorial-flood"],
        ["factorial-lawnmower-flood"],
    ]
    for group in (studies, [quick_variant(study) for study in studies]):
        assert [[s.name for s in family] for family in prior_families(group)] == expected
    other = make_study({**SPEC, "name": "other", "seed": 6, "base": {"prior": "briefed"}})
    assert len(prior_families([make_study(SPEC), other])) == 2  # another seed
