"""Engine physics and invariants: against theory, against the numpy reference, and
deterministic under seeds, workers and block sizes."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import kinetrack.engine.simulate as engine
import naive
from kinetrack import ConfigError, make_scenario, simulate, simulate_run
from kinetrack.engine.noise import standard_normal
from kinetrack.engine.pairs import (
    STATUS_ESCAPED,
    STATUS_OK,
    _find,
    choose_by_freshness,
    visit_every_pair,
)
from kinetrack.engine.plan import motion_replayable
from kinetrack.engine.run import Run, draw_start
from kinetrack.engine.simulate import iterate_run
from kinetrack.metrics import ACC_ONSETS, ACC_PAIRS
from kinetrack.models.exchange import FLOOD, NONE, PAIRWISE
from kinetrack.models.motion import crw_step, floor_divmod, lawnmower_point
from kinetrack.random import RunStreams
from kinetrack.theory import (
    GEOMETRY_ERROR,
    finite_box_factor,
    pair_encounter_rate,
    per_robot_encounter_rate,
)

SHORT = {"duration": 20.0}


# ---------------------------------------------------------------- invariants (hypothesis)
@settings(max_examples=60, deadline=None)
@given(
    side=st.floats(1.0, 500.0),
    speed_fraction=st.floats(0.0, 0.99),
    turn=st.floats(0.0, 5.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_crw_positions_stay_in_arena(side, speed_fraction, turn, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side, (16, 2))
    heading = rng.uniform(0, 2 * math.pi, 16)
    dt = 0.1
    speed = speed_fraction * side / dt
    for _ in range(20):
        crw_step(pos, heading, rng.standard_normal(16), np.full(16, speed), turn, dt, side)
        assert np.all((pos >= 0) & (pos <= side))


@settings(max_examples=200, deadline=None)
@given(
    side=st.floats(5.0, 300.0),
    spacing=st.floats(0.5, 50.0),
    offset_fraction=st.floats(0.0, 0.999),
    axis=st.integers(0, 1),
    forward=st.sampled_from([-1, 1]),
    arc=st.floats(0.0, 1e5),
)
def test_lawnmower_path_is_inside_and_continuous(
    side, spacing, offset_fraction, axis, forward, arc
):
    offset = offset_fraction * min(spacing, side)
    lanes = int(math.floor((side - offset) / spacing)) + 1
    p = lawnmower_point(arc, axis, offset, forward, lanes, side, spacing)
    q = lawnmower_point(arc + 0.37, axis, offset, forward, lanes, side, spacing)
    assert all(0.0 <= c <= side for c in p + q)
    assert math.dist(p, q) <= 0.37 + 1e-7  # moving 0.37 m of arc moves at most 0.37 m


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example(
    n=26,
    side=53.318359375,
    rc=1.0,
    protocol="pairwise",
    motion="lawnmower",
    prior="uninformed",
    seed=0,
)  # once left the arena by 1e-14 m (rounding)
@given(
    n=st.integers(1, 30),
    side=st.floats(20.0, 200.0),
    rc=st.floats(1.0, 40.0),
    protocol=st.sampled_from(["pairwise", "flood", "none", "oracle"]),
    motion=st.sampled_from(["crw", "lawnmower"]),
    prior=st.sampled_from(["uninformed", "briefed", "uniform"]),
    seed=st.integers(0, 10**6),
)
def test_run_invariants(n, side, rc, protocol, motion, prior, seed):
    """Positions in the arena, 0 <= AoI <= t for every robot, stamps never decrease."""
    sc = make_scenario(
        n_robots=n,
        arena_side=side,
        comm_radius=rc,
        protocol=protocol,
        robot_motion=motion,
        prior=prior,
        duration=15.0,
        sense_radius=8.0,
    )
    previous = None
    for run in iterate_run(sc, seed):
        pos, stamp = run.state.pos, run.state.stamp
        assert np.all((pos >= 0) & (pos <= side))
        age = run.step - np.maximum(stamp, 0)
        assert np.all(age >= 0) and np.all(age <= run.step)
        if previous is not None:
            assert np.all(stamp >= previous)
        previous = stamp.copy()
    metrics = run.metrics()
    assert 0 <= metrics["aoi"] <= sc.duration
    assert 0 <= metrics["informed_fraction"] <= 1 and 0 <= metrics["fresh_fraction"] <= 1


def test_series_bounds_and_window_agree(seed):
    sc = make_scenario(duration=60.0)
    records, series = simulate(sc, replicates=2, seed=seed, series=True)
    assert len(series) == 2 * sc.n_steps
    assert np.all(series["aoi"] >= 0) and np.all(series["aoi"] <= series["t"] + 1e-9)
    assert series["informed_fraction"].between(0, 1).all()
    window = series[series["step"] > sc.n_steps - sc.window_steps]
    means = window.groupby("replicate")[["aoi", "error", "informed_fraction"]].mean()
    for name in ("aoi", "error", "informed_fraction"):
        np.testing.assert_allclose(means[name].to_numpy(), records[name].to_numpy(), rtol=1e-9)


# ------------------------------------------------------------------------ theory checks
def test_protocol_ordering_on_base_scenario(seed):
    """Error: oracle < pairwise < none, on the base scenario over 20 seeds."""
    means = {}
    for protocol in ("oracle", "pairwise", "none"):
        df = simulate(make_scenario(protocol=protocol), replicates=20, seed=seed)
        means[protocol] = (df["error"].mean(), df["error"].std() / math.sqrt(20))
    (o, so), (p, sp), (z, sz) = means["oracle"], means["pairwise"], means["none"]
    assert o + 2 * math.hypot(so, sp) < p
    assert p + 2 * math.hypot(sp, sz) < z


def _mean_se(values) -> tuple[float, float]:
    values = np.asarray(values, dtype=float)
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(len(values)))


def test_encounter_lemma_on_sparse_arena(seed):
    """Measured pair and per-robot encounter rates match c * 8 v_r r_c / (pi A) and
    (N - 1) times it, within 4 standard errors of the replicate mean.

    Large sparse arena (L = 1000 m, r_c = 10 m, Lambda ~ 0.06), whole run as the window.
    """
    sc = make_scenario(n_robots=200, arena_side=1000.0, comm_radius=10.0, steady_fraction=1.0)
    df = simulate(sc, replicates=24, seed=seed)
    assert finite_box_factor(10.0, 1000.0) == pytest.approx(1 - 4 * 0.01 / math.pi + 1e-4 / math.pi)
    mean, se = _mean_se(df["pair_encounter_rate"])
    assert abs(mean - pair_encounter_rate(2.0, 10.0, 1000.0)) <= 4 * se
    mean, se = _mean_se(df["encounter_rate"])
    assert abs(mean - per_robot_encounter_rate(200, 2.0, 10.0, 1000.0)) <= 4 * se


def test_encounter_rate_with_finite_box_at_base(seed):
    """At the base condition the finite-box factor (0.87) is needed to explain the rate:
    with it the rate agrees within 4 SE, without it the lemma is off by far more."""
    df = simulate(make_scenario(steady_fraction=1.0), replicates=20, seed=seed)
    mean, se = _mean_se(df["pair_encounter_rate"])
    assert abs(mean - pair_encounter_rate(2.0, 10.0, 100.0)) <= 4 * se
    assert pair_encounter_rate(2.0, 10.0, 100.0, finite_box=False) - mean > 8 * se


def test_geometry_reference(seed):
    """No sharing, uniform prior, target far faster than robots: error -> e_inf."""
    assert GEOMETRY_ERROR == pytest.approx(0.36869, abs=1e-5)
    sc = make_scenario(protocol="none", prior="uniform", target_speed=50.0)
    df = simulate(sc, replicates=10, seed=seed)
    mean, se = _mean_se(df["error"])
    assert abs(mean - GEOMETRY_ERROR) <= 4 * se + 0.005


def test_geometry_limit_under_pairwise_sharing(seed):
    """With sharing, error rises with target speed and saturates toward e_inf: the faster
    the target, the less a shared estimate of any age is worth (the speed-driven limit)."""
    stats = {
        speed: _mean_se(
            simulate(make_scenario(target_speed=speed), replicates=20, seed=seed)["error"]
        )
        for speed in (0.5, 2.0, 8.0, 64.0)
    }
    means = [stats[speed][0] for speed in sorted(stats)]
    assert means == sorted(means)  # error rises with the target's speed
    (low, se_low), (high, se_high) = stats[0.5], stats[8.0]
    assert high - low > 4 * math.hypot(se_low, se_high)
    gap_8 = GEOMETRY_ERROR - stats[8.0][0]
    gap_64 = GEOMETRY_ERROR - stats[64.0][0]
    assert gap_64 < gap_8 - 2 * math.hypot(stats[8.0][1], stats[64.0][1])  # closing in
    assert -4 * stats[64.0][1] <= gap_64 < 0.06  # near e_inf, not above it


def test_seeding_is_the_seed_sequence_of_the_run(seed):
    """Run (i, r) draws from SeedSequence(seed, spawn_key=(i, r)): its robots start where
    that sequence's first child stream puts them, its target where the third does."""
    sc = make_scenario(n_robots=7, duration=1.0)
    for condition, replicate in ((0, 0), (3, 1), (12, 9)):
        children = np.random.SeedSequence(seed, spawn_key=(condition, replicate)).spawn(5)
        robots = np.random.default_rng(children[0]).uniform(0.0, 100.0, (7, 2))
        target = np.random.default_rng(children[2]).uniform(0.0, 100.0, 2)
        run = engine.Run(sc, seed, condition, replicate, series=False)
        np.testing.assert_array_equal(run.state.pos, robots)
        np.testing.assert_array_equal(run.target_pos[0], target)
    other = engine.Run(sc, seed + 1, 0, 0, series=False)
    assert not np.array_equal(other.state.pos, engine.Run(sc, seed, 0, 0, False).state.pos)


def _chain(protocol: str, robots: int = 6) -> np.ndarray:
    """Informed fraction per step for a still chain of robots 9 m apart (r_c = 10 m, so
    only neighbours talk), the target parked on robot 0 (r_s = 5 m: only it senses)."""
    sc = make_scenario(
        n_robots=robots, duration=1.0, protocol=protocol, robot_speed=1.0, target_speed=1.0
    )
    steps = sc.n_steps
    line = np.stack([5.0 + 9.0 * np.arange(robots), np.full(robots, 50.0)], axis=1)
    replay = engine.Replay(
        robot_pos=np.broadcast_to(line, (steps + 1, robots, 2)).copy(),
        target_pos=np.tile([5.0, 50.0], (steps + 1, 1)),
        target_vel=np.zeros((steps + 1, 2)),
    )
    return engine.replay_run(sc, replay, series=True).series[:, 2]


def test_pairwise_moves_one_hop_per_step_and_flood_all_hops():
    robots = 6
    pairwise = _chain("pairwise", robots)
    # Step 1: robot 0 senses and robot 1 copies it; then one more robot per step.
    expected = np.minimum(np.arange(2, len(pairwise) + 2), robots) / robots
    np.testing.assert_allclose(pairwise, expected)
    np.testing.assert_allclose(_chain("flood", robots), 1.0)
    np.testing.assert_allclose(_chain("none", robots), 1 / robots)
    np.testing.assert_allclose(_chain("oracle", robots), 1.0)


def test_regime_coordinates(seed):
    sc = make_scenario(
        n_robots=20, arena_side=150.0, comm_radius=15.0, target_speed=4.0, duration=40.0
    )
    df = simulate(sc, replicates=2, seed=seed)
    assert np.allclose(df["coverage"], 20 * math.pi * 15.0**2 / 150.0**2)
    assert np.allclose(df["staleness"], 4.0 * df["aoi"] / (150.0 * math.sqrt(2)))


# ------------------------------------------------------------ against the numpy reference
REFERENCE_CASES = [
    {},
    {"protocol": "flood"},
    {"protocol": "oracle"},
    {"protocol": "none"},
    {"robot_motion": "lawnmower"},
    {"robot_motion": "lawnmower", "protocol": "flood", "sense_radius": 12.0},
    {"prior": "briefed", "estimator": "constant_velocity"},
    {"prior": "uniform", "obs_noise": 1.5, "target_motion": "waypoint"},
    {"target_motion": "billiard", "n_robots": 15, "steady_fraction": 0.3},
    {"n_robots": 1},
    {"n_robots": 120, "arena_side": 60.0, "comm_radius": 4.0, "tau_fresh": 1.0},
    {"n_robots": 30, "arena_side": 500.0, "comm_radius": 60.0, "turn_noise": 2.0},
    {"duration": 0.1},
]


@pytest.mark.parametrize(
    "case", REFERENCE_CASES, ids=lambda c: ",".join(map(str, c.values())) or "base"
)
def test_engine_matches_numpy_reference(case, seed):
    sc = make_scenario({**SHORT, **case})
    fast = simulate_run(sc, seed, 3, 1).metrics
    slow, _ = naive.run(sc, seed, 3, 1)
    for name, value in slow.items():
        assert fast[name] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), name


def test_engine_matches_reference_full_length_series(seed):
    sc = make_scenario()
    fast = simulate_run(sc, seed, 0, 0, series=True)
    slow, series = naive.run(sc, seed, 0, 0, series=True)
    np.testing.assert_allclose(fast.series, series, rtol=1e-9, atol=1e-12)
    assert fast.metrics["error"] == pytest.approx(slow["error"], rel=1e-9)


# ---------------------------------------------------------------- choosing by freshness
@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 40),
    side=st.floats(5.0, 200.0),
    radius=st.floats(0.5, 60.0),
    levels=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
)
def test_choosing_by_freshness_is_the_pairwise_rule(n, side, radius, levels, seed):
    """The walk in order of freshness chooses what the rule over every pair chooses
    (naive.freshest), with many tied stamps, from any starting order, and keeps the
    order a permutation sorted by stamp (newest first), then id."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, side, (n, 2))
    order = rng.permutation(n).astype(np.int64)
    for _ in range(3):  # the order is kept from call to call
        stamp = rng.integers(-1, levels, n).astype(np.int64)
        source = np.full(n, -7, dtype=np.int64)
        assert choose_by_freshness(pos, side, radius, stamp, source, order) == STATUS_OK
        dx = pos[:, None, 0] - pos[None, :, 0]
        dy = pos[:, None, 1] - pos[None, :, 1]
        near = dx * dx + dy * dy <= radius * radius
        np.testing.assert_array_equal(source, naive.freshest(stamp, near))
        assert sorted(order.tolist()) == list(range(n))
        keys = [(-stamp[i], i) for i in order]
        assert keys == sorted(keys)
        pos = np.clip(pos + rng.normal(0.0, 0.1 * side, pos.shape), 0.0, side)
    pos[-1, 1] = side * (1.0 + 1e-9)  # a robot outside is reported, as the pair search does
    assert choose_by_freshness(pos, side, radius, stamp, source, order) == STATUS_ESCAPED


@settings(max_examples=80, deadline=None)
@given(
    n=st.integers(1, 20),
    side=st.floats(5.0, 200.0),
    radius=st.floats(0.5, 60.0),
    protocol=st.sampled_from([PAIRWISE, FLOOD, NONE]),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_pair_of_a_small_team_is_the_rule_over_pairs(n, side, radius, protocol, seed):
    """Testing every pair counts the pairs in range and the onsets, makes the pairwise
    choices (naive.freshest) and joins the flood's components, as the rule over all
    pairs of the numpy twin says."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, side, (n, 2))
    prev = np.clip(pos + rng.normal(0.0, 0.2 * radius, pos.shape), 0.0, side)
    stamp = rng.integers(-1, 4, n).astype(np.int64)
    source, best, parent = np.arange(n), stamp.copy(), np.arange(n)
    pairs, onsets, status = visit_every_pair(
        pos, prev, side, radius, protocol, stamp, source, best, parent, True
    )
    assert status == STATUS_OK

    def near_of(points):
        dx = points[:, None, 0] - points[None, :, 0]
        dy = points[:, None, 1] - points[None, :, 1]
        return np.triu(dx * dx + dy * dy <= radius * radius, 1)

    near, before = near_of(pos), near_of(prev)
    assert pairs == near.sum() and onsets == (near & ~before).sum()
    if protocol == PAIRWISE:
        np.testing.assert_array_equal(source, naive.freshest(stamp, near | near.T))
    if protocol == FLOOD:
        from scipy.sparse.csgraph import connected_components

        _, labels = connected_components(near | near.T, directed=False)
        lowest = {label: np.flatnonzero(labels == label).min() for label in set(labels)}
        assert [_find(parent, i) for i in range(n)] == [lowest[label] for label in labels]
    pos[-1, 0] = -1e-9
    assert (
        visit_every_pair(pos, prev, side, radius, protocol, stamp, source, best, parent, True)[2]
        == STATUS_ESCAPED
    )


FRESHNESS_CASES = [
    {"n_robots": 60, "arena_side": 40.0, "comm_radius": 15.0},
    {"n_robots": 90, "arena_side": 150.0, "comm_radius": 5.0},
    {"n_robots": 25, "robot_motion": "lawnmower", "arena_side": 60.0},
    {"n_robots": 5, "arena_side": 30.0, "prior": "briefed", "obs_noise": 1.0},
    {"n_robots": 40, "target_motion": "waypoint", "prior": "uniform"},
    {"n_robots": 12, "arena_side": 40.0, "protocol": "flood"},
    {"n_robots": 9, "arena_side": 60.0, "protocol": "oracle", "robot_motion": "lawnmower"},
    {"n_robots": 15, "arena_side": 50.0, "protocol": "none"},
    {"n_robots": 30, "arena_side": 60.0, "n_targets": 3},
    {"n_robots": 30, "arena_side": 60.0, "n_targets": 3, "bandwidth": 1},
    {"n_robots": 30, "map_name": "cave"},
    {
        "groups": [
            {"name": "fast", "count": 20, "robot_speed": 3.0},
            {"name": "mowers", "count": 10, "robot_motion": "lawnmower"},
        ]
    },
]


@pytest.mark.parametrize("flag", ["by_freshness", "every_pair"])
@pytest.mark.parametrize("case", FRESHNESS_CASES, ids=lambda c: ",".join(map(str, c.values())))
def test_runs_on_either_pair_search_are_the_same_runs(case, flag, seed):
    """Forced on or off, the choice by freshness and the test of every pair leave every
    estimate at the window's start, and every metric, exactly as the cell list does."""
    sc = make_scenario({"duration": 40.0, **case})

    def run(on):
        one = Run(sc, seed, 1, 0, series=False)
        one.settings = one.settings._replace(**{flag: on})
        one.advance(one.settings.window_first - 1)
        held = [array.copy() for array in one.estimates]
        while one.step < sc.n_steps:
            one.advance(97)
        return held, one.metrics()

    (held_on, metrics_on), (held_off, metrics_off) = run(True), run(False)
    for on, off in zip(held_on, held_off, strict=True):
        np.testing.assert_array_equal(on, off)
    assert metrics_on == pytest.approx(metrics_off, rel=0, abs=0, nan_ok=True)
    assert (held_on[1] > 0).any()  # someone sensed or was told before the window


# ------------------------------------------------------------------------- determinism
def test_same_seed_same_output_any_workers(seed):
    sc = make_scenario(duration=30.0)
    one = simulate(sc, replicates=4, seed=seed, workers=1)
    two = simulate(sc, replicates=4, seed=seed, workers=2)
    again = simulate(sc, replicates=4, seed=seed, workers=2)
    pd.testing.assert_frame_equal(one, two)
    pd.testing.assert_frame_equal(two, again)
    other = simulate(sc, replicates=4, seed=seed + 1, workers=1)
    assert not np.allclose(one["error"], other["error"])


def test_block_size_does_not_change_results(monkeypatch, seed):
    sc = make_scenario(duration=30.0, obs_noise=0.5)
    whole = simulate_run(sc, seed).metrics
    monkeypatch.setattr(engine, "DRAWS_PER_BLOCK", 7 * sc.n_robots)
    blocked = simulate_run(sc, seed).metrics
    assert whole == blocked


def test_protocols_share_trajectories(seed):
    """The exchange draws nothing: runs differing only in protocol see the same motion."""
    base = make_scenario(duration=10.0)
    a = list(iterate_run(base, seed))[-1].state.pos.copy()
    b = list(iterate_run(base.replace(protocol="none"), seed))[-1].state.pos.copy()
    np.testing.assert_array_equal(a, b)


SHARED_CASES = [
    {},  # the paper's kernel, the walk's turns drawn whole
    {"robot_motion": "lawnmower"},  # no turns to share
    {"n_robots": 80, "arena_side": 50.0, "comm_radius": 20.0, "obs_noise": 0.5},
    {"n_robots": 30, "failure_rate": 0.01, "n_targets": 2},  # the options' kernel
    {"map_name": "cave"},
    {"robot_motion": "rendezvous"},  # the same draws, though not the same paths
]


@pytest.mark.parametrize("case", SHARED_CASES, ids=lambda c: ",".join(map(str, c.values())))
def test_protocols_sharing_their_draws_are_the_runs_alone(case, seed):
    """simulate_protocols draws once what the runs of a seed key share; each run must be
    exactly simulate_run's (its team a copy: a shared team would start the second run
    where the first ended)."""
    base = make_scenario(duration=30.0, **case)
    scenarios = [base.replace(protocol=p) for p in ("pairwise", "none", "oracle", "pairwise")]
    shared = engine.simulate_protocols(scenarios, seed, 3, 1)
    for scenario, result in zip(scenarios, shared, strict=True):
        assert result.metrics == simulate_run(scenario, seed, 3, 1).metrics
    assert shared[0].metrics == shared[3].metrics


def test_motion_is_replayed_only_where_no_path_depends_on_what_robots_know():
    """The first run's motion serves the others only on the paper's kernel, for robots
    that do not steer by their estimates, and for a record of at most one block."""
    assert motion_replayable(make_scenario())
    assert motion_replayable(make_scenario(robot_motion="lawnmower"))
    assert not motion_replayable(make_scenario(robot_motion="rendezvous"))
    assert not motion_replayable(make_scenario(failure_rate=0.01))  # the options' kernel
    assert not motion_replayable(make_scenario(map_name="cave"))
    assert not motion_replayable(make_scenario(n_robots=160))  # 2 x 2001 x 160 > one block


def test_replayed_runs_take_the_first_runs_motion_and_pair_counts(seed):
    """A run replaying a recorded motion with its pair counts gives exactly the run that
    walks and counts: the record is each step's positions after the move, by robot id."""
    scenario = make_scenario(duration=30.0, protocol="none")
    first = Run(scenario, seed, 0, 1, False, record_motion=True)
    first.advance(scenario.n_steps)
    walked = [run.state.pos.copy() for run in iterate_run(scenario, seed, 0, 1)]
    np.testing.assert_array_equal(first.acc.positions[1:], np.array(walked))
    total = first.acc.total
    start = draw_start(scenario, RunStreams.for_run(seed, 0, 1), scenario.n_steps)
    start = start._replace(
        motion=first.acc.positions, pair_counts=(total[ACC_PAIRS], total[ACC_ONSETS])
    )
    oracle = scenario.replace(protocol="oracle")
    replayed = Run(oracle, seed, 0, 1, False, start=start)
    assert not replayed.settings.count_pairs
    replayed.advance(oracle.n_steps)
    assert replayed.metrics() == simulate_run(oracle, seed, 0, 1).metrics
    assert replayed.metrics()["neighbors"] > 0


def test_shared_draws_over_several_blocks(monkeypatch, seed):
    """A run longer than one block of draws shares its start but draws its own turns."""
    monkeypatch.setattr(engine, "DRAWS_PER_BLOCK", 7 * 40)
    base = make_scenario(duration=30.0)
    scenarios = [base, base.replace(protocol="none")]
    shared = engine.simulate_protocols(scenarios, seed, 0, 2, contacts=True)
    for scenario, result in zip(scenarios, shared, strict=True):
        alone = simulate_run(scenario, seed, 0, 2, contacts=True)
        assert result.metrics == alone.metrics
        pd.testing.assert_frame_equal(result.contacts, alone.contacts)


def test_shared_draws_only_for_scenarios_alike_but_in_protocol():
    base = make_scenario(duration=5.0)
    with pytest.raises(ConfigError, match=r"scenarios\[1\] must differ from scenarios\[0\] only"):
        engine.simulate_protocols([base, base.replace(protocol="none", n_robots=41)])
    assert engine.simulate_protocols([]) == []
    with pytest.raises(ConfigError, match="scenarios must be a list of scenarios"):
        engine.simulate_protocols(base)
    with pytest.raises(ConfigError, match=r"scenarios\[1\] must be a Scenario"):
        engine.simulate_protocols([base, {"n_robots": 3}])


@settings(max_examples=300, deadline=None)
@given(
    st.floats(1e-6, 1e6),
    st.one_of(st.floats(0.0, 60.0), st.integers(0, 60).map(float)),
    st.sampled_from([-1, 0, 1]),
)
@example(3.0, 2.0, 0)
@example(0.1, 30.0, -1)
@example(2.5, 0.0, 0)
def test_floor_divmod_is_pythons(divisor, quotient, nudge):
    """The lawnmower's exact long division (models/motion.py) gives Python's ``//`` and
    ``%`` bit for bit, at exact multiples and one ulp either side of them too."""
    dividend = float(np.nextafter(divisor * quotient, math.inf * nudge)) if nudge else (
        divisor * quotient
    )  # fmt: skip
    for a, b in ((dividend, divisor), (-dividend, divisor), (math.inf, divisor)):
        q, r = floor_divmod(a, b)
        expected = (a // b, a % b)
        assert (q, r) == expected or all(map(math.isnan, (q, *expected))), (a, b)
        assert math.copysign(1.0, r) == math.copysign(1.0, expected[1]) or math.isnan(r)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 2**63 - 1),
    st.lists(st.integers(0, 40), min_size=1, max_size=3).map(tuple),
)
def test_compiled_normals_are_numpys(stream_seed, shape):
    """kinetrack.engine.noise.standard_normal draws numpy's ``standard_normal(shape)`` exactly,
    and leaves the generator where numpy's would."""
    ours, theirs = np.random.default_rng(stream_seed), np.random.default_rng(stream_seed)
    drawn = standard_normal(ours, shape)
    expected = theirs.standard_normal(shape)
    assert drawn.shape == expected.shape and drawn.dtype == np.float64
    np.testing.assert_array_equal(drawn, expected)
    assert ours.bit_generator.state == theirs.bit_generator.state
    np.testing.assert_array_equal(ours.random(3), theirs.random(3))


def test_compiled_normals_take_numpys_slow_paths():
    """A long draw, through every branch of the ziggurat: the wedges and the tail (values
    beyond r = 3.654..., which only the tail's loop returns), equal to numpy's."""
    drawn = standard_normal(np.random.default_rng(11), (400_000,))
    np.testing.assert_array_equal(drawn, np.random.default_rng(11).standard_normal(400_000))
    assert np.count_nonzero(np.abs(drawn) > 3.6541528853610088) >= 20


@pytest.mark.parametrize("offset", [-1, 0])
def test_normals_either_side_of_the_compiled_draws_are_numpys(offset):
    """Below :data:`~kinetrack.engine.noise.COMPILED_DRAWS` numpy draws, from it on the
    compiled fill: the same values and the same generator state either way."""
    from kinetrack.engine.noise import COMPILED_DRAWS

    shape = (COMPILED_DRAWS + offset, 1)
    ours, theirs = np.random.default_rng(3), np.random.default_rng(3)
    np.testing.assert_array_equal(standard_normal(ours, shape), theirs.standard_normal(shape))
    assert ours.bit_generator.state == theirs.bit_generator.state
