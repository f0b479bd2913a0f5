"""Robots kept in cell order (kinetrack.engine.storage): large teams get the same runs as
robots stored by id, whichever way each step finds its pairs. The threshold is lowered
so that a small team takes the large teams' path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinetrack.engine.plan as engine_plan
import kinetrack.engine.run as engine_run
from kinetrack import make_scenario, simulate_run
from kinetrack.engine.pairs import STATUS_ESCAPED, STATUS_OK
from kinetrack.engine.plan import skin_width
from kinetrack.engine.simulate import Run
from kinetrack.engine.state import Estimates
from kinetrack.engine.storage import (
    SEARCH_FRESH,
    SEARCH_IN_PLACE,
    Reorder,
    track_drift,
)

TEAM = {"duration": 30.0, "n_robots": 200, "arena_side": 220.0}
DENSE = {**TEAM, "arena_side": 120.0}  # Lambda = 4.4: many neighbours offer the same stamp


@pytest.fixture
def cell_order(monkeypatch):
    """Every team is kept in cell order, sorted every 3 steps, drawn 2 steps at a time."""
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1)
    monkeypatch.setattr(engine_run, "SORT_EVERY", 3)
    monkeypatch.setattr("kinetrack.engine.simulate.DRAWS_PER_BLOCK", 400)


def same_metrics(plain: dict, ordered: dict) -> None:
    """Equal, but for the rounding of error sums added in another order."""
    assert plain.keys() == ordered.keys()
    for key, value in plain.items():
        assert ordered[key] == pytest.approx(value, rel=1e-12, nan_ok=True), key
    for key in ("onsets", "hops_mean", "relayed_fraction", "informed_fraction"):
        assert ordered[key] == plain[key], key


def searches(sc, seed) -> np.ndarray:
    """How a run's steps found their pairs: (on the sort's cells, on fresh cells)."""
    run = Run(sc, seed, 0, 0, False)
    while run.step < sc.n_steps:
        run.advance(2)
    return run.work.searches.copy()


@pytest.mark.parametrize("protocol", ["pairwise", "flood", "oracle", "none"])
def test_cell_order_gives_the_same_run(cell_order, monkeypatch, seed, protocol):
    # sensing noise makes stamps tie between different values: ties must go by robot id
    sc = make_scenario(**DENSE, protocol=protocol, obs_noise=1.5)
    ordered = simulate_run(sc, seed)
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1 << 40)
    plain = simulate_run(sc, seed)
    same_metrics(plain.metrics, ordered.metrics)


def test_slow_teams_search_on_the_sorts_cells(cell_order, seed):
    counts = searches(make_scenario(**TEAM), seed)
    assert counts[SEARCH_IN_PLACE] == make_scenario(**TEAM).n_steps
    assert counts[SEARCH_FRESH] == 0


def test_fast_robots_get_fresh_cells_and_the_same_run(cell_order, monkeypatch, seed):
    # r_c = 4: the skin is 1.4 m, but a robot moves 3 m a step, so no step stays in place
    sc = make_scenario(**TEAM, comm_radius=4.0, robot_speed=30.0, sense_radius=8.0)
    assert skin_width(sc) == pytest.approx(1.4)
    counts = searches(sc, seed)
    assert counts[SEARCH_FRESH] == sc.n_steps
    ordered = simulate_run(sc, seed)
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1 << 40)
    same_metrics(simulate_run(sc, seed).metrics, ordered.metrics)


def test_mixed_speeds_use_both_searches(cell_order, monkeypatch, seed):
    groups = [
        {"name": "slow", "count": 150, "robot_speed": 1.0},
        {"name": "fast", "count": 50, "robot_speed": 12.0},
    ]
    sc = make_scenario(duration=30.0, arena_side=220.0, groups=groups)
    monkeypatch.setattr(engine_run, "SORT_EVERY", 40)  # sorts come when the drift is due
    counts = searches(sc, seed)
    assert counts[SEARCH_IN_PLACE] > 0
    assert counts[SEARCH_FRESH] > 0
    ordered = simulate_run(sc, seed)
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1 << 40)
    same_metrics(simulate_run(sc, seed).metrics, ordered.metrics)


def test_cell_ordered_storage_of_options(cell_order, monkeypatch, seed):
    sc = make_scenario(**TEAM, n_targets=2)
    ordered = simulate_run(sc, seed, contacts=True)
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1 << 40)
    plain = simulate_run(sc, seed, contacts=True)
    same_metrics(plain.metrics, ordered.metrics)
    assert ordered.contacts.equals(plain.contacts)


def test_cell_ordered_storage_of_a_mixed_noisy_team(cell_order, monkeypatch, seed):
    groups = [
        {"name": "walkers", "count": 120, "robot_speed": 3.0, "comm_radius": 8.0},
        {"name": "mowers", "count": 50, "robot_motion": "lawnmower", "sense_radius": 6.0},
        {"name": "meeters", "count": 30, "robot_motion": "rendezvous", "comm_radius": 14.0},
    ]
    sc = make_scenario(duration=30.0, arena_side=220.0, groups=groups, obs_noise=1.5)
    ordered = simulate_run(sc, seed)
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1 << 40)
    same_metrics(simulate_run(sc, seed).metrics, ordered.metrics)


def test_drift_adds_the_largest_step_and_flags_an_escape():
    prev = np.array([[1.0, 1.0], [5.0, 5.0]])
    drift = np.array([0.5])
    assert track_drift(prev + [[3.0, 4.0], [0.0, 1.0]], prev, 10.0, drift) == STATUS_OK
    assert drift[0] == pytest.approx(5.5)
    assert track_drift(prev + [[0.0, 9.5], [0.0, 0.0]], prev, 10.0, drift) == STATUS_ESCAPED


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 60), st.integers(1, 3), st.integers(0, 2**32 - 1))
def test_reorder_moves_every_array_like_fancy_indexing(n, k, draw):
    rng = np.random.default_rng(draw)
    sc = make_scenario(n_robots=n, duration=1.0, n_targets=k)
    team = Run(sc, draw % 1000, 0, 0, False).team
    team = team._replace(heading=rng.random(n), pos=rng.random((n, 2)))
    stamps, hops = rng.integers(-1, 9, (k, n)), rng.integers(0, 9, (k, n))
    estimates = Estimates(rng.random((k, n, 4)), stamps, hops)
    reorder = Reorder()
    for _ in range(2):  # the second call writes into the arrays the first one replaced
        order = rng.permutation(n)
        ids = team.robot_id.copy()
        moved_team, moved = reorder(team, estimates, order)
        for name in ("pos", "heading", "speed", "robot_id", "lane_phase"):
            np.testing.assert_array_equal(getattr(moved_team, name), getattr(team, name)[order])
        for before, after in zip(estimates, moved, strict=True):
            np.testing.assert_array_equal(after, before[:, order])
        np.testing.assert_array_equal(moved_team.slot_of[ids[order]], np.arange(n))
        team, estimates = moved_team, moved  # as a run passes them back


LAYOUT_CHECK = """
import kinetrack.engine.plan as engine_plan
from kinetrack import make_scenario, simulate_run
from kinetrack.engine import kernels
groups = [{"name": "a", "count": 4}, {"name": "b", "count": 4, "robot_motion": "rendezvous"}]
teams = [{"n_robots": 8}, {"n_robots": 8, "robot_motion": "rendezvous"}]
teams += [{"n_robots": 8, "n_targets": 2}, {"groups": groups}]
for threshold in (engine_plan.SORT_THRESHOLD, 1):  # stored by id, then kept in cell order
    engine_plan.SORT_THRESHOLD = threshold
    for fields in teams:
        simulate_run(make_scenario(duration=1.0, obs_noise=1.0, **fields), 1)
kernels_used = (kernels.run_steps, kernels.run_steps_options, kernels.run_steps_sorted)
print([len(kernel.signatures) for kernel in kernels_used])
"""


def test_draws_taken_by_slot_keep_the_kernels_one_compiled_layout():
    """A team in cell order reads its draws by slot; taken with ``[:, ids]`` they were
    F-ordered or strided, and numba compiled each kernel again for them (15 s each in a
    fresh install). In a fresh process, every kernel is compiled (or loaded) once."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", LAYOUT_CHECK], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["[1,", "1,", "1]"], done.stdout
