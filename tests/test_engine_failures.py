"""Robot failures (docs/model.md, "Robot failures"): a failed robot stops for good, the team
is measured over its working robots, and a rate of 0 is the model without the option.

The engine is also checked against the plain-numpy twin (tests/naive.py) on failure cases
in test_engine_options.py."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from kinetrack import ConfigError, iterate_run, make_scenario, simulate, simulate_run
from kinetrack.engine.fields import NEVER
from kinetrack.engine.plan import Kernel, plan_run
from kinetrack.engine.run import Run


def test_no_failure_rate_is_the_paper_kernel_and_a_rate_the_options_one():
    assert plan_run(make_scenario()).kernel is Kernel.LEAN
    assert plan_run(make_scenario(failure_rate=0.01)).kernel is Kernel.OPTIONS
    assert plan_run(make_scenario(failure_rate=0.01, map_name="cave")).kernel is Kernel.MAP
    groups = [{"name": "a", "count": 5}, {"name": "b", "count": 5, "failure_rate": 0.1}]
    assert plan_run(make_scenario(groups=groups)).failures


def test_a_rate_too_small_to_fail_anyone_gives_the_same_run(seed):
    """The failure times come from their own stream: a team whose robots cannot fail
    within the run moves, senses and exchanges exactly as without the option."""
    base = make_scenario(duration=30.0, n_robots=30)
    slow = base.replace(failure_rate=1e-12)
    for a, b in zip(iterate_run(base, seed), iterate_run(slow, seed), strict=True):
        np.testing.assert_array_equal(a.state.pos, b.state.pos)
        np.testing.assert_array_equal(a.state.stamps, b.state.stamps)
    plain, rare = simulate_run(base, seed).metrics, simulate_run(slow, seed).metrics
    assert rare["alive_fraction"] == 1.0
    for name, value in plain.items():  # the same sums, as means of the steps' means
        assert rare[name] == pytest.approx(value, rel=1e-12, nan_ok=True), name


def test_a_failed_robot_stays_where_it_failed(seed):
    sc = make_scenario(duration=40.0, n_robots=20, failure_rate=0.03)
    run = Run(sc, seed, 0, 0, False)
    fail_step = run.team.fail_step[np.argsort(run.team.robot_id)]
    failed = np.flatnonzero(fail_step <= sc.n_steps)
    assert 5 <= failed.size < 20  # some fail within the run, not all
    where = {}
    for run in iterate_run(sc, seed):
        pos = run.state.pos
        for i in failed:
            if run.step == fail_step[i] - 1:
                where[i] = pos[i].copy()  # the end of its last working step
            elif run.step >= fail_step[i] and fail_step[i] > 1:
                np.testing.assert_array_equal(pos[i], where[i])
    moving = np.flatnonzero(fail_step > sc.n_steps)
    assert moving.size > 0


def test_working_robots_move_as_without_failures(seed):
    """Failure draws shift no other draw: robots that have not failed walk the same
    paths (crw motion does not depend on what a robot knows)."""
    base = make_scenario(duration=20.0, n_robots=25, protocol="none")
    lossy = base.replace(failure_rate=0.05)
    fail_step = Run(lossy, seed, 0, 0, False).team.fail_step  # by id: no sorting here
    for a, b in zip(iterate_run(base, seed), iterate_run(lossy, seed), strict=True):
        working = fail_step > a.step
        np.testing.assert_array_equal(a.state.pos[working], b.state.pos[working])


def test_a_groups_rate_is_its_own():
    groups = [
        {"name": "fragile", "count": 10, "failure_rate": 0.5},
        {"name": "sturdy", "count": 6},
    ]
    sc = make_scenario(groups=groups, duration=10.0)
    team = Run(sc, 1, 0, 0, False).team
    assert np.all(team.fail_step[team.group == 1] == NEVER)
    assert np.all(team.fail_step[team.group == 0] < NEVER)
    metrics = simulate_run(sc, 1).metrics
    assert 6 / 16 <= metrics["alive_fraction"] < 0.5  # the sturdy six never fail


def test_alive_fraction_is_the_survival_curve_over_the_window(seed):
    """E[alive_fraction] = mean over window steps k of exp(-lambda k dt). Tolerance: 4
    standard errors of the replicate mean, asserted below 5% of the value, so that a
    real 5% bias (say a failure one step late or early at this rate) cannot pass."""
    rate = 0.01
    sc = make_scenario(n_robots=200, duration=100.0, arena_side=220.0, failure_rate=rate)
    runs = simulate(sc, replicates=16, seed=seed, workers=1)["alive_fraction"]
    k = np.arange(sc.n_steps - sc.window_steps + 1, sc.n_steps + 1)
    expected = np.exp(-rate * k * sc.dt).mean()
    se = runs.std(ddof=1) / math.sqrt(len(runs))
    assert 4 * se < 0.05 * expected
    assert abs(runs.mean() - expected) < 4 * se, (runs.mean(), expected, se)


def test_error_rises_with_the_failure_rate(seed):
    """More failures, fewer robots to sense and relay: the mean error rises, each step
    by more than 3 standard errors of the paired differences (common seeds)."""
    base = make_scenario(duration=100.0)
    errors = [
        simulate(base.replace(failure_rate=rate), replicates=16, seed=seed, workers=1)["error"]
        for rate in (0.0, 0.02, 0.08)
    ]
    for lower, higher in zip(errors, errors[1:], strict=False):
        diff = higher.to_numpy() - lower.to_numpy()
        assert diff.mean() > 3 * diff.std(ddof=1) / math.sqrt(diff.size), diff


def test_a_team_that_is_all_gone_is_uninformed(seed):
    sc = make_scenario(duration=10.0, n_robots=10, failure_rate=1e3, uninformed_error=0.8)
    result = simulate_run(sc, seed, series=True)
    m = result.metrics
    assert m["alive_fraction"] == 0.0
    assert m["error"] == pytest.approx(0.8, rel=1e-12)  # a sum of 50 steps of 0.8
    assert m["informed_fraction"] == 0.0 and m["fresh_fraction"] == 0.0
    for name in ("aoi", "neighbors", "encounter_rate", "staleness", "pair_encounter_rate"):
        assert math.isnan(m[name]), name
    assert np.isnan(result.series[:, 0]).all() and (result.series[:, 1] == 0.8).all()


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"failure_rate": -1.0}, "failure_rate must be >= 0 (got -1.0)"),
        ({"failure_rate": 1e7}, "failure_rate must be <= 1e+06 (got 10000000.0)"),
        (
            {"groups": [{"name": "a", "count": 2, "failure_rate": -0.5}]},
            "groups[0].failure_rate must be >= 0",
        ),
    ],
)
def test_bad_rates_are_refused_by_name(fields, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        make_scenario(fields)
