"""The engine's options beyond the paper (docs/model.md, "Beyond the paper"): robot groups,
several targets, lossy links, lineage, contact logs and rendezvous. Each is checked
against the numpy reference, against theory, and against the default model it reduces to.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import naive
from kinetrack import ConfigError, make_scenario, simulate, simulate_run, theory
from kinetrack.engine.simulate import Replay, Run, iterate_run, replay_run

SHORT = {"duration": 20.0}
SCOUTS = {"name": "scouts", "count": 12, "robot_speed": 4.0, "comm_radius": 6.0}
RELAYS = {"name": "relays", "count": 8, "robot_speed": 1.0, "comm_radius": 15.0}


def shared(metrics: dict) -> dict:
    """The metrics every run has (not the per-group or per-target columns)."""
    return {k: v for k, v in metrics.items() if "_target_" not in k and not k.endswith("_a")}


def same(a: dict, b: dict) -> None:
    """Value for value, NaN equal to NaN."""
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key] or (math.isnan(a[key]) and math.isnan(b[key])), key


# ------------------------------------------------------------------- reduce to the default
def test_one_group_equals_the_homogeneous_team(seed):
    base = make_scenario(duration=60.0)
    grouped = make_scenario(duration=60.0, groups=[{"name": "a", "count": 40}])
    assert grouped.n_robots == 40 and grouped.coverage == base.coverage
    one = simulate_run(grouped, seed).metrics
    same(shared(one), simulate_run(base, seed).metrics)
    assert one["error_a"] == pytest.approx(one["error"], rel=1e-12)
    assert one["aoi_a"] == pytest.approx(one["aoi"], rel=1e-12)


def test_two_identical_groups_equal_one_group_of_their_total(seed):
    whole = make_scenario(**SHORT, groups=[{**RELAYS, "name": "all", "count": 30}])
    split = make_scenario(
        **SHORT, groups=[{**RELAYS, "count": 18}, {**RELAYS, "name": "b", "count": 12}]
    )
    a = simulate_run(whole, seed).metrics
    b = simulate_run(split, seed).metrics
    for key in ("error", "aoi", "informed_fraction", "encounter_rate", "hops_mean", "neighbors"):
        assert a[key] == b[key], key
    # the group columns average back to the team's
    mean = (18 * b["error_relays"] + 12 * b["error_b"]) / 30
    assert mean == pytest.approx(b["error"], rel=1e-12)


def test_one_target_and_full_links_and_unlimited_bandwidth_are_the_default(seed):
    base = make_scenario(**SHORT)
    for options in ({"n_targets": 1}, {"link_success": 1.0}, {"bandwidth": 1}):
        same(simulate_run(base.replace(**options), seed).metrics, simulate_run(base, seed).metrics)


# --------------------------------------------------------------- against the numpy reference
OPTION_CASES = [
    {"groups": [SCOUTS, RELAYS]},
    {"groups": [SCOUTS, {**RELAYS, "robot_motion": "lawnmower"}], "protocol": "flood"},
    {"n_targets": 3, "prior": "uniform", "obs_noise": 1.0},
    {"n_targets": 4, "bandwidth": 1, "n_robots": 30},
    {"n_targets": 2, "bandwidth": 1, "protocol": "flood", "target_motion": "waypoint"},
    {"link_success": 0.3},
    {"link_success": 0.5, "protocol": "flood", "n_robots": 60},
    {"robot_motion": "rendezvous", "tau_fresh": 8.0},
    {"groups": [{**SCOUTS, "robot_motion": "rendezvous"}, RELAYS], "rendezvous_point": [20, 70]},
    {"n_targets": 2, "protocol": "oracle", "estimator": "constant_velocity", "prior": "briefed"},
    # robot failures: a failed robot stops, senses and exchanges nothing and is not measured
    {"failure_rate": 0.04},
    {"failure_rate": 0.04, "protocol": "flood", "link_success": 0.5},
    {"failure_rate": 0.06, "protocol": "oracle", "n_targets": 2, "bandwidth": 1},
    {"groups": [{**SCOUTS, "failure_rate": 0.08}, {**RELAYS, "robot_motion": "lawnmower"}]},
    {"failure_rate": 0.03, "robot_motion": "rendezvous", "tau_fresh": 8.0},
]


@pytest.mark.parametrize("case", OPTION_CASES, ids=lambda c: ",".join(map(str, c)))
def test_options_match_numpy_reference(case, seed):
    sc = make_scenario({**SHORT, **case})
    fast = simulate_run(sc, seed, 2, 1, contacts=True, hop_counts=True)
    slow = naive.simulate(sc, seed, 2, 1)
    assert fast.metrics.keys() == slow["metrics"].keys() | {"onsets"}
    for name, value in slow["metrics"].items():
        assert fast.metrics[name] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), name
    np.testing.assert_array_equal(fast.hop_counts, slow["hop_counts"])
    log = fast.contacts
    got = sorted(zip(log.i, log.j, log.start_step, log.end_step, strict=True))
    assert got == sorted(slow["contacts"])


def test_link_draws_match_the_reference_hash():
    key = np.uint64(0x0123456789ABCDEF)
    from kinetrack.models.exchange import link_draw

    for step, a, b in [(0, 0, 1), (7, 5, 3), (1999, 10**6, 12), (3, 2**40, 2**41)]:
        assert link_draw(key, step, a, b) == naive.link_draw(int(key), step, a, b)
        assert link_draw(key, step, a, b) == link_draw(key, step, b, a)


# ----------------------------------------------------------------------------- links
def test_no_link_is_no_sharing_and_every_link_is_pairwise(seed):
    base = make_scenario(**SHORT)
    none = simulate_run(base.replace(protocol="none"), seed).metrics
    for protocol in ("pairwise", "flood"):
        lossy = simulate_run(base.replace(protocol=protocol, link_success=0.0), seed).metrics
        same(lossy, none)
    same(
        simulate_run(base.replace(link_success=1.0), seed).metrics,
        simulate_run(base, seed).metrics,
    )


def test_error_falls_as_links_succeed(seed):
    sc = make_scenario(duration=100.0)
    means = []
    for p in (0.0, 0.01, 0.1, 1.0):
        runs = simulate(sc.replace(link_success=p), replicates=6, seed=seed, workers=1)
        means.append(runs["error"].mean())
    assert means[0] > means[1] > means[2] > means[3]


def test_link_loss_keeps_the_trajectories(seed):
    base = make_scenario(duration=5.0)
    a = list(iterate_run(base, seed))[-1].state.pos.copy()
    b = list(iterate_run(base.replace(link_success=0.2), seed))[-1].state.pos.copy()
    np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- targets
def test_each_of_three_targets_tracks_like_one(seed):
    sc = make_scenario(duration=60.0)
    one = simulate(sc, replicates=16, seed=seed, workers=1)["error"]
    three = simulate(sc.replace(n_targets=3), replicates=16, seed=seed + 1, workers=1)
    for k in range(3):
        column = three[f"error_target_{k}"]
        se = math.hypot(one.std(ddof=1) / 4, column.std(ddof=1) / 4)
        assert abs(column.mean() - one.mean()) < 4 * se
    mean_of_targets = three[[f"error_target_{k}" for k in range(3)]].mean(axis=1)
    np.testing.assert_allclose(three["error"], mean_of_targets, rtol=1e-12)


def test_a_bandwidth_limit_only_ever_ages_news(seed):
    """Exchange copies the freshest stamp on offer, so with the same trajectories (a limit
    draws nothing) a robot under a limit never holds a newer stamp than without one:
    by induction over steps, limited stamps <= unlimited stamps, robot by robot and
    target by target. So the team AoI with a limit is at least the unlimited one at every
    step of every run (an exact check, no tolerance), and larger in most runs: the
    differences are skewed (a run where targets crowd one robot pays much more), so a
    sign count, not a mean over a few runs, says the limit bites."""
    sc = make_scenario(duration=60.0, n_targets=4)
    differences = []
    for replicate in range(8):
        free = simulate_run(sc, seed, 0, replicate, series=True).series[:, 0]
        tight = simulate_run(sc.replace(bandwidth=1), seed, 0, replicate, series=True).series
        assert (tight[:, 0] >= free - 1e-9).all(), replicate
        differences.append(tight[:, 0].mean() - free.mean())
    assert sum(d > 0 for d in differences) >= 7  # 8 of 8 here; 7 or more: p < 0.04 by chance


# ----------------------------------------------------------------------------- lineage
def chain_run(protocol: str, steps: int = 12):
    """Five robots fixed on a line 8 m apart (r_c = 10), the target beside robot 0."""
    n = 5
    robots = np.zeros((steps + 1, n, 2))
    robots[:, :, 0] = 10.0 + 8.0 * np.arange(n)
    robots[:, :, 1] = 50.0
    target = np.tile([10.0, 52.0], (steps + 1, 1))
    sc = make_scenario(
        n_robots=n, duration=steps * 0.1, protocol=protocol, target_speed=0.5, steady_fraction=1.0
    )
    run = Run(sc, 1, 0, 0, False, replay=Replay(robots, target, np.zeros_like(target)))
    run.advance(steps)
    return run


def test_hops_count_handovers_along_a_chain():
    run = chain_run("pairwise")
    np.testing.assert_array_equal(run.state.hops[:, 0], np.arange(5))
    metrics = run.metrics()
    assert 0 < metrics["relayed_fraction"] < 1 and metrics["hops_mean"] > 1
    flood = chain_run("flood")
    np.testing.assert_array_equal(flood.state.hops[:, 0], [0, 1, 1, 1, 1])


def test_no_sharing_has_no_hops(seed):
    m = simulate_run(make_scenario(**SHORT, protocol="none"), seed).metrics
    assert m["hops_mean"] == 0 and m["relayed_fraction"] == 0


def test_hop_histogram_counts_informed_robot_steps(seed):
    sc = make_scenario(**SHORT)
    result = simulate_run(sc, seed, hop_counts=True)
    counts = result.hop_counts
    informed = result.metrics["informed_fraction"] * sc.n_robots * sc.window_steps
    assert counts.sum() == pytest.approx(informed)
    mean = (np.arange(counts.size) * counts).sum() / counts.sum()
    assert mean == pytest.approx(result.metrics["hops_mean"])


def test_gamma_from_paths_is_the_documented_formula_on_the_twins_metrics(seed):
    """Gamma from paths, (1 + hops_mean) / (encounter_rate x pi^2 r_c / (8 v_r Lambda)),
    and the measured Gamma, AoI over the ideal AoI, written here from docs/model.md and
    evaluated on the plain-numpy twin's metrics: they equal kinetrack's to rounding, so a
    bias of any size in the lineage, the encounter count or the formula fails."""
    sc = make_scenario(duration=40.0)
    table = theory.compare_gamma(simulate(sc, replicates=1, seed=seed, workers=1))
    twin, _ = naive.run(sc, seed, 0, 0)
    ideal = math.pi**2 * sc.comm_radius / (8 * sc.robot_speed * twin["coverage"])
    paths = (1 + twin["hops_mean"]) / (twin["encounter_rate"] * ideal)
    assert table["gamma_paths"].iloc[0] == pytest.approx(paths, rel=1e-9)
    assert table["gamma_measured"].iloc[0] == pytest.approx(twin["aoi"] / ideal, rel=1e-9)


def test_gamma_from_paths_is_of_the_measured_order(seed):
    """The path estimate is an approximation (one inter-encounter wait per handover),
    not an identity: over the factorial its ratio to the measured Gamma runs from about
    0.5 to 2 (the report's lineage section gives its spread). So this is an order check
    only, on the base condition, where 16 runs of 200 s give a mean ratio of 0.79 with a
    standard error of 0.05; the exact check is the test above."""
    runs = simulate(make_scenario(duration=200.0), replicates=8, seed=seed, workers=1)
    ratio = theory.compare_gamma(runs)["gamma_ratio"]
    assert 0.5 < ratio.mean() < 1.25 and ratio.between(0.25, 2.0).all()


# ----------------------------------------------------------------------------- contacts
def test_contact_onsets_in_the_window_equal_the_onsets_metric(seed):
    sc = make_scenario(duration=60.0)
    result = simulate_run(sc, seed, contacts=True)
    log = result.contacts
    first = sc.n_steps - sc.window_steps + 1
    assert (log.start_step >= first).sum() == result.metrics["onsets"]
    assert ((log.end_step == -1) == log.end.isna()).all()
    assert (log.i < log.j).all() and (log.end.dropna() > log.start[log.end.notna()]).all()
    # the metrics are those of a run without a log
    same(result.metrics, simulate_run(sc, seed).metrics)


def test_a_full_contact_log_is_regrown_not_cut(monkeypatch, seed):
    sc = make_scenario(duration=30.0)
    whole = simulate_run(sc, seed, contacts=True).contacts
    monkeypatch.setattr("kinetrack.engine.simulate.contact_capacity", lambda scenario: 3)
    regrown = simulate_run(sc, seed, contacts=True).contacts
    assert len(whole) > 3
    assert whole.equals(regrown)


def test_two_speed_team_meets_at_the_summed_lemma_rate():
    """Sparse arena: onsets per second against the lemma summed over every pair, with the
    mean relative speed of two isotropic speeds; and, in a run long against the
    inter-contact time, each kind of pair's mean onset-to-onset time against its rate."""
    fast, slow = (10, 6.0, 4.0), (10, 1.5, 4.0)
    groups = [
        {"name": "fast", "count": 10, "robot_speed": 6.0, "comm_radius": 4.0},
        {"name": "slow", "count": 10, "robot_speed": 1.5, "comm_radius": 4.0},
    ]
    sc = make_scenario(arena_side=100.0, duration=15000.0, groups=groups, steady_fraction=1.0)
    assert sc.coverage < 0.11
    # Tolerance: 4 standard errors of the replicate mean, and the replicates are enough
    # that 4 standard errors are under 5% of the prediction (asserted), so a real 5% bias
    # fails. Measured: 12 runs give a relative standard error of 0.3% (team), and 0.3%
    # to 1.1% per pair kind (slow-slow pairs meet least).
    replicates = 12
    runs = simulate(sc, replicates=replicates, seed=7, workers=2)
    measured = runs["onsets"] / sc.duration
    predicted = theory.team_onset_rate([fast, slow], sc.arena_side)
    se = measured.std(ddof=1) / math.sqrt(replicates)
    assert 4 * se < 0.05 * predicted
    assert abs(measured.mean() - predicted) < 4 * se
    pairs = (45, 100, 45)  # fast-fast, fast-slow, slow-slow pairs of 10 + 10 robots
    per_kind = np.zeros((replicates, 3))
    for replicate in range(replicates):
        log = simulate_run(sc, 7, 0, replicate, contacts=True).contacts
        kind = (log.i >= 10).astype(int) + (log.j >= 10).astype(int)
        per_kind[replicate] = np.bincount(kind, minlength=3) / pairs / sc.duration
    # A pair's onsets per second is the inverse of its mean inter-contact time, without
    # the censoring that biases the mean of the gaps inside one run (a pair's first and
    # last gaps are cut by the run's ends: about 1 / (rate T) low, 5% for slow pairs).
    for kind, (va, vb) in enumerate([(6.0, 6.0), (6.0, 1.5), (1.5, 1.5)]):
        rate = float(theory.mixed_pair_rate(va, vb, 4.0, sc.arena_side))
        se = per_kind[:, kind].std(ddof=1) / math.sqrt(replicates)
        assert 4 * se < 0.05 * rate, kind
        assert abs(per_kind[:, kind].mean() - rate) < 4 * se, kind


def test_mean_relative_speed_reduces_to_the_lemma():
    v = np.array([0.5, 2.0, 7.0])
    np.testing.assert_allclose(theory.mean_relative_speed(v, v), 4 * v / math.pi)
    np.testing.assert_allclose(
        theory.mixed_pair_rate(v, v, 10.0, 100.0), theory.pair_encounter_rate(v, 10.0, 100.0)
    )
    assert theory.mean_relative_speed(3.0, 0.0) == pytest.approx(3.0)  # one mover


# ----------------------------------------------------------------------------- rendezvous
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    side=st.floats(20.0, 200.0),
    fx=st.floats(0.0, 1.0),
    fy=st.floats(0.0, 1.0),
    speed=st.floats(0.1, 30.0),
    seed=st.integers(0, 10**6),
)
def test_rendezvous_robots_stay_inside(side, fx, fy, speed, seed):
    sc = make_scenario(
        n_robots=12, arena_side=side, robot_motion="rendezvous", duration=10.0,
        robot_speed=min(speed, 0.9 * side / 0.1), sense_radius=side / 4,
        rendezvous_point=[fx * side, fy * side], tau_fresh=5.0,
    )  # fmt: skip
    for run in iterate_run(sc, seed):
        assert np.all((run.state.pos >= 0) & (run.state.pos <= side))


def test_informed_rendezvous_robots_gather_at_the_point(seed):
    sc = make_scenario(duration=60.0, robot_motion="rendezvous", tau_fresh=1e6, prior="briefed")
    run = list(iterate_run(sc, seed))[-1]
    distance = np.linalg.norm(run.state.pos - np.array(sc.meeting_point), axis=1)
    # every robot holds a fresh estimate (briefed, tau huge): all hover within r_c/2 + v dt
    assert distance.max() <= sc.comm_radius / 2 + sc.robot_speed * sc.dt + 1e-9


# ----------------------------------------------------------------------------- replay
def test_replay_accepts_link_loss(seed):
    steps = 50
    rng = np.random.default_rng(seed)
    robots = rng.uniform(0, 100, (steps + 1, 10, 2))
    target = rng.uniform(0, 100, (steps + 1, 2))
    sc = make_scenario(n_robots=10, duration=steps * 0.1, link_success=0.5)
    result = replay_run(sc, Replay(robots, target, np.zeros_like(target)), seed)
    assert 0 <= result.metrics["error"] <= 1


# ----------------------------------------------------------------------------- the edge
@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"n_targets": 0}, "n_targets must be >= 1 (got 0)"),
        ({"bandwidth": 0}, "bandwidth must be >= 1 (got 0)"),
        ({"link_success": 1.5}, "link_success must be <= 1 (got 1.5)"),
        ({"link_success": -0.1}, "link_success must be >= 0 (got -0.1)"),
        ({"groups": [{"name": "a", "count": -2}]}, "groups[0].count must be >= 1 (got -2)"),
        ({"groups": [{"name": "a", "count": 2, "colour": 1}]}, "groups[0]: unknown field"),
        ({"groups": [{"name": "a", "count": 2, "comm_radus": 1}]}, "did you mean 'comm_radius'"),
        ({"groups": [{"name": "a", "count": 2}], "n_robots": 5}, "n_robots must equal"),
        ({"groups": []}, "groups must be a non-empty list"),
        ({"groups": [{"name": "x y", "count": 2}]}, "groups[0].name must be"),
        ({"groups": [{"name": "a", "count": 2}, {"name": "a", "count": 1}]}, "distinct names"),
        ({"rendezvous_point": [150, 5]}, "rendezvous_point must lie in the arena"),
        ({"robot_motion": "rendevous"}, "did you mean 'rendezvous'"),
    ],
)
def test_new_fields_are_refused_with_one_line(fields, message):
    with pytest.raises(ConfigError) as info:
        make_scenario(fields)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_cli_reads_groups_from_a_config_file(cli, tmp_path):
    config = tmp_path / "team.toml"
    config.write_text(
        'duration = 20.0\nn_targets = 2\n[[groups]]\nname = "scouts"\ncount = 10\n'
        'robot_speed = 4.0\n[[groups]]\nname = "relays"\ncount = 5\ncomm_radius = 20.0\n'
    )
    code, out, err = cli("run", "--config", config, "--replicates", "2", "--json")
    assert code == 0, err
    assert '"error_scouts"' in out and '"aoi_target_1"' in out
    code, out, err = cli("run", "--config", config, "--n-robots", "9")
    assert code == 2 and "n_robots must equal the groups' total count 15" in err


def test_common_draws_give_common_paths_except_for_rendezvous(seed):
    """docs/model.md section 8: the protocol draws nothing, so a crw team moves the same
    under any protocol; rendezvous robots move by what they know, so theirs part."""
    finals = {}
    for motion in ("crw", "rendezvous"):
        for protocol in ("none", "pairwise"):
            sc = make_scenario(robot_motion=motion, protocol=protocol)  # the base, 200 s
            finals[motion, protocol] = list(iterate_run(sc, seed))[-1].state.pos.copy()
    np.testing.assert_array_equal(finals["crw", "none"], finals["crw", "pairwise"])
    moved = np.linalg.norm(finals["rendezvous", "none"] - finals["rendezvous", "pairwise"], axis=1)
    assert (moved > 1e-9).sum() >= 5  # several robots end elsewhere once they are told


@pytest.mark.parametrize(
    ("bandwidth", "kept"),
    [
        (1, [0, 0, 1]),  # gains 4, 4, 12: only target 2's estimate is taken
        (2, [1, 0, 1]),  # then the tie of 4 and 4 goes to the lower target index
        (3, [1, 1, 1]),  # as many as offered: nothing is limited
    ],
)
def test_the_bandwidth_limiter_keeps_the_largest_gains_worked_by_hand(bandwidth, kept):
    """docs/model.md "Several targets and bandwidth", by hand. Robot 0 holds stamps
    (5, none, 8) of targets 0-2; robot 1 offers (9, 3, 20). The gains s_new - s_own are
    9 - 5 = 4, 3 - (-1) = 4 and 20 - 8 = 12. Robot 1 is offered nothing newer."""
    from kinetrack.models.exchange import limit_bandwidth

    stamp = np.array([[5, 9], [-1, 3], [8, 20]], dtype=np.int64)  # (K, N)
    source = np.array([[1, 1], [1, 1], [1, 1]], dtype=np.int64)  # both adopt robot 1's
    limit_bandwidth(source, stamp, bandwidth, np.zeros(3, dtype=np.int64))
    assert source[:, 0].tolist() == kept
    assert source[:, 1].tolist() == [1, 1, 1]  # robot 1 keeps its own (offered nothing)


def test_the_bandwidth_limiter_prefers_the_staler_estimate_over_the_lower_index():
    """Two targets whose gains differ: the older one held (gain 7) wins over target 0
    (gain 2), although a tie would have gone to target 0."""
    from kinetrack.models.exchange import limit_bandwidth

    stamp = np.array([[10, 12], [1, 8]], dtype=np.int64)
    source = np.array([[1, 1], [1, 1]], dtype=np.int64)
    limit_bandwidth(source, stamp, 1, np.zeros(2, dtype=np.int64))
    assert source[:, 0].tolist() == [0, 1]
