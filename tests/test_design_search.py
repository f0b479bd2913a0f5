"""Inverse design: the monotone fit and its crossing on synthetic data with known answers,
and the sequential search on the engine (docs/model.md section 12, "Inverse design")."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from kinetrack import make_scenario, simulate
from kinetrack.analysis.monotone import (
    PowerFit,
    bootstrap_crossings,
    crossing,
    power_fit,
    value_statistic,
)
from kinetrack.config import ConfigError
from kinetrack.design.inverse import design, design_frontier, frontier_table, run_design


def synthetic(values, replicates, noise, seed=0, shared=0.0):
    """Runs whose error is 3 / value plus noise: a shared per-replicate offset (common
    seeds) and an independent part."""
    rng = np.random.default_rng(seed)
    offsets = rng.normal(0.0, shared, replicates)
    rows = []
    for value in values:
        errors = 3.0 / value + offsets + rng.normal(0.0, noise, replicates)
        rows.append(pd.DataFrame({"value": float(value), "replicate": np.arange(replicates),
                                  "error": errors}))  # fmt: skip
    return pd.concat(rows, ignore_index=True)


def test_power_fit_recovers_a_power_law_and_keeps_the_physics_sign():
    values = np.array([10.0, 20.0, 40.0, 80.0])
    fit = power_fit(values, 2.0 * values**-0.5, np.ones(4), larger_helps=True)
    assert fit.slope == pytest.approx(-0.5) and math.exp(fit.intercept) == pytest.approx(2.0)
    rising = power_fit(values, 0.01 * values, np.ones(4), larger_helps=True)
    assert rising.slope == 0.0  # never a fit in which more robots do worse
    assert power_fit(values, 0.01 * values, np.ones(4), larger_helps=False).slope == pytest.approx(
        1
    )
    weighted = power_fit(values, np.array([0.3, 0.15, 0.2, 0.0375]), np.array([1, 1, 0, 1]), True)
    assert weighted.slope == pytest.approx(-1.0)  # a value with no runs has no weight


@pytest.mark.parametrize("larger_helps", [True, False])
def test_crossing_is_exact_inside_and_not_extrapolated(larger_helps):
    slope = -1.0 if larger_helps else 1.0
    intercept = math.log(3.0) if larger_helps else math.log(0.003)
    fit = PowerFit(intercept, slope, 10.0, 40.0)
    target = 0.1
    expected = 30.0 if larger_helps else 100.0 / 3.0
    assert crossing(fit, target, larger_helps) == pytest.approx(expected)
    beyond = crossing(fit, 0.5 if larger_helps else 0.01, larger_helps)
    if larger_helps:  # meets everywhere above the fitted values: beyond the least helpful
        assert beyond == -math.inf
    else:  # a larger arena hurts and even the smallest fitted misses: nowhere in reach
        assert math.isnan(beyond)
    flat = PowerFit(math.log(0.2), 0.0, 10.0, 40.0)
    assert math.isnan(crossing(flat, 0.1, larger_helps))
    assert crossing(flat, 0.3, larger_helps) == (-math.inf if larger_helps else math.inf)


def test_value_statistic_takes_mean_or_quantile():
    runs = synthetic([10, 20], 101, 0.01)
    means = value_statistic(runs)
    assert means["runs"].tolist() == [101, 101]
    assert means["statistic"].iloc[0] == pytest.approx(runs[runs.value == 10].error.mean())
    q90 = value_statistic(runs, quantile=0.9)["statistic"].iloc[1]
    assert q90 == pytest.approx(np.quantile(runs[runs.value == 20].error, 0.9))


def test_bootstrap_interval_covers_the_known_crossing_at_its_stated_rate():
    """On 60 synthetic data sets whose crossing is exactly 30, the 90% bootstrap interval
    covers it in 80-98% of them (60 draws of a 90% rate: 3 standard errors either side)."""
    covered = 0
    for seed in range(60):
        runs = synthetic([20, 25, 30, 36, 45], 40, 0.01, seed=seed, shared=0.005)
        low, high = np.percentile(bootstrap_crossings(runs, 0.1, True, draws=200), [5, 95])
        covered += low <= 30.0 <= high
    assert 48 <= covered <= 59


def test_bootstrap_keeps_common_seeds_paired():
    """A shared offset moves every value together; resampling whole replicates keeps the
    values' differences, so the crossing's spread is the offset's, not more."""
    runs = synthetic([20, 30, 45], 50, 0.0, seed=3, shared=0.004)
    draws = bootstrap_crossings(runs, 0.1, True, draws=300, seed=1)
    assert np.isfinite(draws).all()
    # 3/x + c = 0.1 => x = 3 / (0.1 - c); the offsets' mean's SE is 0.004 / sqrt(50)
    spread = 3 / (0.1 - 0.004 / math.sqrt(50)) - 30
    assert np.std(draws) == pytest.approx(spread, rel=0.35)


# ------------------------------------------------------------------------ on the engine
@pytest.fixture(scope="module")
def small_design():
    sc = make_scenario(duration=60.0, n_robots=20)
    return sc, design(sc, 0.3, "n_robots", replicates=6, seed=4, max_runs=400)


def test_design_answer_its_interval_and_its_runs(small_design):
    sc, result = small_design
    answer = result.confirmed_value
    low, high = result.interval
    assert answer is not None and low <= answer <= high
    assert result.runs == sum(s["runs"] for s in result.simulations) <= 400 + result.answer_runs
    at_answer = [s for s in result.simulations if s["value"] == answer][0]
    assert at_answer["runs"] == result.answer_runs
    again = simulate(sc.replace(n_robots=int(answer)), replicates=result.answer_runs, seed=4)
    assert again["error"].mean() == pytest.approx(result.simulated_error, rel=1e-12)
    assert result.spread["q50"] == pytest.approx(again["error"].median(), rel=1e-12)
    assert result.never_saw == int((again["informed_fraction"] == 0).sum())


def test_design_fit_is_monotone_where_the_runs_are_not(small_design):
    _, result = small_design
    fitted = [(s["value"], s["fitted"]) for s in result.simulations if s["fitted"] is not None]
    values = [f for _, f in sorted(fitted)]
    assert len(values) >= 3 and all(a >= b for a, b in zip(values, values[1:], strict=False))


def test_design_is_the_same_for_the_same_seed(small_design):
    sc, result = small_design
    again = design(sc, 0.3, "n_robots", replicates=6, seed=4, max_runs=400)
    assert again.confirmed_value == result.confirmed_value and again.runs == result.runs
    assert again.simulated_error == result.simulated_error


def test_design_quantile_needs_more_than_the_mean():
    sc = make_scenario(duration=60.0, n_robots=20)
    mean = design(sc, 0.3, "n_robots", replicates=6, seed=2, max_runs=300)
    tail = design(sc, 0.3, "n_robots", replicates=6, seed=2, max_runs=300, quantile=0.9)
    assert tail.confirmed_value > mean.confirmed_value
    assert "90% of runs' error" in tail.message


def test_design_larger_arena_hurts():
    result = design(make_scenario(duration=60.0), 0.3, "arena_side", replicates=6, seed=2,
                    max_runs=300)  # fmt: skip
    fitted = sorted((s["value"], s["fitted"]) for s in result.simulations if s["fitted"])
    assert all(a <= b for (_, a), (_, b) in zip(fitted, fitted[1:], strict=False))
    assert result.confirmed_value is not None and "largest arena_side" in result.message


def test_frontier_over_radio_range(tmp_path):
    sc = make_scenario(duration=60.0, n_robots=20)
    rows = design_frontier(sc, 0.35, "n_robots", "comm_radius", [8.0, 16.0], replicates=6,
                           seed=2, max_runs=200)  # fmt: skip
    table = frontier_table(rows, "comm_radius")
    assert table["comm_radius"].tolist() == [8.0, 16.0]
    assert table["answer"].iloc[0] > table["answer"].iloc[1]  # a longer radio needs fewer
    with pytest.raises(ConfigError, match="over must differ from vary"):
        design_frontier(sc, 0.3, "n_robots", "n_robots", [1.0])
    with pytest.raises(ConfigError, match="over must be a numeric scenario field"):
        design_frontier(sc, 0.3, "n_robots", "protocol", [1.0])


def test_design_that_no_value_reaches_names_the_most_helpful_value_on_a_tie():
    sc = make_scenario(duration=20.0, n_robots=10)  # too short for any exchange to matter
    result = design(sc, 0.3, "link_success", replicates=2, seed=1, max_runs=40)
    (tie,) = {s["statistic"] for s in result.simulations}  # the same error at every p
    assert result.confirmed_value is None and len(result.simulations) > 1
    assert f"every value tried simulates to {tie:.4f}, even the most helpful, 1 (" in result.message


def test_a_design_that_no_value_reaches_has_tried_the_range_end_or_says_it_did_not():
    """From the surrogate's start (p = 0.001) the walk took 12 steps of 1.5x, stopped at
    p = 0.086, and said "no link_success in [0.001, 1] reaches": a claim about a range it
    never reached. Its last step is now the range's end; a budget spent before it says so."""
    sc = make_scenario(duration=20.0)  # 40 robots, too short for 0.3 at any p
    result = design(sc, 0.3, "link_success", replicates=2, seed=1, max_runs=40)
    assert result.confirmed_value is None
    assert 1.0 in {s["value"] for s in result.simulations}
    assert "no link_success in [0.001, 1] reaches mean error <= 0.3" in result.message
    short = design(sc, 0.3, "link_success", replicates=2, seed=1, max_runs=8)
    assert 1.0 not in {s["value"] for s in short.simulations}
    assert "in [0.001, 1]" not in short.message
    assert "1, the range's end, was not reached: raise `max_runs`" in short.message


def test_design_refuses_bad_input():
    sc = make_scenario()
    with pytest.raises(ConfigError, match=r"quantile must be > 0 and < 1 \(got 1.5\)"):
        design(sc, 0.2, "n_robots", quantile=1.5)
    with pytest.raises(ConfigError, match="max_runs must be >= 4 x replicates"):
        design(sc, 0.2, "n_robots", replicates=10, max_runs=20)


def test_design_cli_table_json_and_figures(cli, tmp_path):
    import json

    args = ["design", "--target-error", "0.3", "--vary", "n_robots", "--duration", "60",
            "--n-robots", "20", "--replicates", "6", "--max-runs", "200"]  # fmt: skip
    code, out, err = cli(*args, "--plot", tmp_path / "d.png")
    assert code == 0, err
    assert "90% interval" in out and "never saw the target" in out and "fitted" in out
    assert (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"
    code, out, _ = cli(*args, "--json")
    payload = json.loads(out)
    assert code == 0 and payload["interval"][0] <= payload["confirmed_value"]
    code, out, err = cli(*args, "--over", "comm_radius", "8,16", "--plot", tmp_path / "f.svg")
    assert code == 0, err
    assert out.startswith("frontier: smallest n_robots") and (tmp_path / "f.svg").exists()
    code, _, err = cli(*args, "--over", "comm_radius", "6,x")
    assert code == 2 and "over values must be numbers" in err
    code, _, err = cli(*args, "--quantile", "0")
    assert code == 2 and "--quantile must be > 0 and < 1 (got 0.0)" in err
    assert run_design is not None
