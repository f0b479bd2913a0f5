"""The analyses of the studies beyond the paper, on synthetic tables with known answers,
and the theory the design tools use for groups and lossy links."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import naive
from kinetrack import theory
from kinetrack.analysis import paired, readings
from kinetrack.analysis.contacts import contact_rate_check, gap_survival
from kinetrack.analysis.groups import group_counts, split_access_bands
from kinetrack.analysis.lineage import gamma_agreement
from kinetrack.analysis.links import delivery_probability, effective_encounters
from kinetrack.analysis.targets import bandwidth_coupling, error_by_targets
from kinetrack.models.exchange import contacts_delivered
from kinetrack.random import RunStreams, link_key


def logistic(coverage, midpoint, low=0.1, high=0.9, slope=4.0):
    x = np.log10(coverage)
    return low + (high - low) / (1 + np.exp(slope * (x - math.log10(midpoint))))


# ---- groups -----------------------------------------------------------------------------
def test_group_counts_reads_the_groups_json():
    runs = pd.DataFrame(
        {
            "groups": [
                json.dumps([{"name": "scouts", "count": 15}, {"name": "relays", "count": 5}]),
                json.dumps([{"name": "scouts", "count": 20}]),
                None,
            ]
        }
    )
    out = group_counts(runs)
    assert out["count_relays"].tolist() == [5, 0, 0]
    assert out["count_scouts"].tolist() == [15, 20, 0]


def test_split_access_bands_recovers_each_split_midpoint(seed):
    rng = np.random.default_rng(seed)
    coverage = np.geomspace(0.03, 3.0, 9)
    rows = []
    for relays, midpoint in ((0, 0.25), (10, 0.8)):
        for c, lam in enumerate(coverage):
            for r in range(6):
                error = logistic(lam, midpoint) + rng.normal(0, 0.01)
                rows.append((relays, 100 * relays + c, r, lam, error))
    runs = pd.DataFrame(rows, columns=["relays", "condition", "replicate", "coverage", "error"])
    bands = split_access_bands(runs, "relays", reference=(0.2, 0.3), n_boot=150, seed=seed)
    assert bands["midpoint"].tolist() == pytest.approx([0.25, 0.8], rel=0.1)
    assert (bands["interval_low"] < bands["midpoint"]).all()
    assert (bands["interval_high"] > bands["midpoint"]).all()
    assert bands["overlaps_reference"].tolist() == [True, False]


# ---- paired effects ---------------------------------------------------------------------
def _paired_runs(seed, effect):
    rng = np.random.default_rng(seed)
    rows = []
    for n in (10, 40):
        for r in range(20):
            base = rng.uniform(0.2, 0.6)
            rows.append(("crw", n, r, base))
            rows.append(("rendezvous", n, r, base + effect[n] + rng.normal(0, 0.005)))
    return pd.DataFrame(rows, columns=["robot_motion", "n_robots", "replicate", "error"])


def test_paired_effect_finds_a_known_shift_and_no_shift(seed):
    runs = _paired_runs(seed, {10: -0.1, 40: 0.0})
    effects = paired.paired_effect(
        runs, "robot_motion", "crw", "rendezvous", ("n_robots",), n_boot=500, seed=seed
    )
    shifted, flat = effects.iloc[0], effects.iloc[1]
    assert shifted["difference"] == pytest.approx(-0.1, abs=0.005)
    assert shifted["significant"] and shifted["upper"] < 0 and shifted["pairs"] == 20
    assert flat["lower"] < 0.004 and flat["upper"] > -0.004
    ranges = paired.helpful_range(effects, "n_robots")
    assert ranges.loc[0, "levels_lowered"] == 1
    assert ranges.loc[0, "n_robots_low"] == ranges.loc[0, "n_robots_high"] == 10


def test_bandwidth_coupling_pairs_unlimited_with_limited(seed):
    rng = np.random.default_rng(seed)
    rows = []
    for k in (1, 2, 4, 8):
        for r in range(8):
            base = 0.2 + 0.03 * math.log2(k) + rng.normal(0, 0.01)
            rows.append((20, k, r, np.nan, base))
            rows.append((20, k, r, 1.0, base + 0.01 * (k - 1)))
    runs = pd.DataFrame(rows, columns=["n_robots", "n_targets", "replicate", "bandwidth", "error"])
    coupling = bandwidth_coupling(runs, n_boot=200, seed=seed)
    assert coupling["difference"].tolist() == pytest.approx([0.0, 0.01, 0.03, 0.07])
    assert not coupling.loc[0, "significant"]
    table = error_by_targets(runs)
    slope = table[table["bandwidth_limit"] == 0]["slope_per_doubling"].iloc[0]
    assert slope == pytest.approx(0.03, abs=0.01)


# ---- link loss --------------------------------------------------------------------------
def test_delivery_probability_formula():
    steps = np.array([1, 5, 40])
    assert delivery_probability(steps, 1.0).tolist() == [1.0, 1.0, 1.0]
    assert delivery_probability(steps, 0.1) == pytest.approx(1 - 0.9**steps)
    assert delivery_probability(steps, 0.0).tolist() == [0.0, 0.0, 0.0]


def test_contacts_delivered_uses_the_engines_link_draws(seed):
    key = int(RunStreams.for_run(seed, 3, 1).link_key())
    assert key == int(link_key(seed, 3, 1))
    rng = np.random.default_rng(seed)
    low = rng.integers(0, 50, 200)
    high = low + rng.integers(1, 50, 200)
    first = rng.integers(0, 500, 200)
    last = first + rng.integers(0, 30, 200)
    got = contacts_delivered(key, low, high, first, last, 0.05)
    want = [
        any(naive.link_draw(key, s, int(a), int(b)) < 0.05 for s in range(int(f), int(e) + 1))
        for a, b, f, e in zip(low, high, first, last, strict=True)
    ]
    assert got.tolist() == want
    assert 0 < got.sum() < len(got)


def _contact_table(durations, onsets, run_id="0/pairwise/0"):
    rows = []
    for c, (start, steps) in enumerate(zip(onsets, durations, strict=True)):
        rows.append((c % 7, 7 + c, start, start + steps, run_id))
    log = pd.DataFrame(rows, columns=["i", "j", "start_step", "end_step", "run_id"])
    log["start"] = log["start_step"] * 0.1
    log["end"] = log["end_step"] * 0.1
    return log


def test_effective_encounters_counts_window_contacts():
    runs = pd.DataFrame(
        [
            {
                "run_id": "0/pairwise/0",
                "seed": 1,
                "condition": 0,
                "replicate": 0,
                "n_robots": 20,
                "link_success": 1.0,
                "duration": 100.0,
                "dt": 0.1,
                "steady_fraction": 0.5,
            }
        ]
    )
    # 1000 steps; window = steps 501..1000 (50 s); three contacts start inside it
    log = _contact_table([10, 20, 30, 5], [100, 600, 700, 990])
    out = effective_encounters(runs, log).iloc[0]
    assert out["window_contacts"] == 3
    assert out["rate_geometric"] == pytest.approx(2 * 3 / (20 * 50.0))
    assert out["rate_measured"] == out["rate_predicted"] == out["rate_geometric"]
    none = effective_encounters(runs.assign(link_success=0.0), log).iloc[0]
    assert none["rate_measured"] == none["rate_predicted"] == 0.0


# ---- contacts, lineage --------------------------------------------------------------------
def test_contact_rate_check_on_regular_onsets():
    period = 50.0  # every pair meets once per 50 s for 5 s
    rows = []
    for pair in range(3):
        for k in range(40):
            rows.append((pair, pair + 10, k * period, k * period + 5.0, "r0"))
    log = pd.DataFrame(rows, columns=["i", "j", "start", "end", "run_id"])
    runs = pd.DataFrame(
        [
            {
                "run_id": "r0",
                "n_robots": 5,
                "robot_speed": 2.0,
                "comm_radius": 10.0,
                "arena_side": 100.0,
            }
        ]
    )
    row = contact_rate_check(runs, log).iloc[0]
    rate = float(theory.pair_encounter_rate(2.0, 10.0, 100.0))
    assert row["mean_onset_interval"] == pytest.approx(period)
    assert row["mean_gap"] == pytest.approx(period - 5.0)
    assert row["mean_duration"] == pytest.approx(5.0)
    assert row["interval_ratio"] == pytest.approx(period * rate)
    survival = gap_survival(runs, log)
    assert survival["survival"].iloc[0] == 1.0 and survival["survival"].iloc[-1] == 0.0


def test_gamma_agreement_is_perfect_when_paths_explain_the_age():
    means = pd.DataFrame(
        {
            "robot_speed": 2.0,
            "comm_radius": [5.0, 10.0, 20.0, 10.0],
            "coverage": [0.2, 0.6, 1.5, 3.0],
            "encounter_rate": [0.02, 0.05, 0.2, 0.4],
            "hops_mean": [0.5, 1.0, 2.0, 4.0],
        }
    )
    means["aoi"] = (1 + means["hops_mean"]) / means["encounter_rate"]
    agreement = gamma_agreement(means)
    assert agreement.r2 == pytest.approx(1.0)
    assert agreement.table["gamma_ratio"].to_numpy() == pytest.approx(1.0)


# ---- readings ---------------------------------------------------------------------------
def _factorial(seed, midpoint):
    rng = np.random.default_rng(seed)
    rows = []
    levels = (10, 20, 40, 80), (50.0, 100.0, 150.0, 200.0), (5.0, 10.0, 15.0, 20.0)
    condition = 0
    for n in levels[0]:
        for side in levels[1]:
            for radius in levels[2]:
                for speed in (0.5, 1.0, 2.0, 4.0):
                    lam = n * math.pi * radius**2 / side**2
                    x = speed * 20.0 / (side * math.sqrt(2)) / max(lam, 0.05)
                    for r in range(2):
                        error = logistic(lam, midpoint) + 0.02 * x + rng.normal(0, 0.01)
                        rows.append((condition, r, n, side, radius, speed, lam, x, error))
                    condition += 1
    columns = ["condition", "replicate", "n_robots", "arena_side", "comm_radius"]
    columns += ["target_speed", "coverage", "staleness", "error"]
    return pd.DataFrame(rows, columns=columns).assign(protocol="pairwise", robot_speed=2.0)


def test_reading_conclusions_follow_the_data(seed):
    inside = readings.conclusions(_factorial(seed, 0.4), _factorial(seed, 0.4), n_boot=50)
    band = inside.set_index("conclusion")["holds"]
    assert band["access band: inflection inside the paper's band"]
    assert band["lawnmower: error falls with Lambda (Spearman rho)"]
    outside = readings.conclusions(_factorial(seed, 3.0), n_boot=50)
    assert not outside.set_index("conclusion")["holds"][
        "access band: inflection inside the paper's band"
    ]
    assert len(outside) == len(inside) - 1  # no lawnmower row without its runs
    assert readings._ordering({"X": 0.1, "Lambda": 0.7, "Lambda, X": 0.8}) == (
        "X < Lambda < Lambda, X"
    )


# ---- theory for the design tools ----------------------------------------------------------
def test_team_ideal_aoi_reduces_to_the_homogeneous_formula():
    lam = 40 * math.pi * 10.0**2 / 100.0**2
    one = theory.ideal_aoi_team([(40, 2.0, 10.0)], 100.0)
    assert one == pytest.approx(float(theory.ideal_aoi(2.0, 10.0, lam)))
    split = theory.ideal_aoi_team([(25, 2.0, 10.0), (15, 2.0, 10.0)], 100.0)
    assert split == pytest.approx(one)
    faster = theory.ideal_aoi_team([(20, 2.0, 10.0), (20, 6.0, 10.0)], 100.0)
    assert faster < one


def test_contact_delivery_against_monte_carlo(seed):
    rng = np.random.default_rng(seed)
    impact = rng.uniform(0, 1, 200_000)
    for p in (0.01, 0.05, 0.3):
        steps = np.maximum(1.0, 2 * 10.0 * np.sqrt(1 - impact**2) / (2.5 * 0.1))
        monte_carlo = float(np.mean(1 - (1 - p) ** steps))
        assert theory.contact_delivery(p, 10.0, 2.5, 0.1) == pytest.approx(monte_carlo, abs=0.005)
    values = [theory.contact_delivery(p, 10.0, 2.5, 0.1) for p in (0.0, 0.01, 0.1, 1.0)]
    assert values[0] == 0.0 and values[-1] == 1.0 and values == sorted(values)
