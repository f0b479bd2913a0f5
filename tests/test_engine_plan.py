"""The kernel plan decides how a run is stepped, and the field list sizes its memory."""

from __future__ import annotations

import numpy as np
import pytest

import kinetrack.engine.plan as engine_plan
from kinetrack import make_scenario
from kinetrack.engine.fields import ESTIMATE_FIELDS, TEAM_FIELDS, robot_bytes
from kinetrack.engine.plan import Kernel, plan_run, run_bytes
from kinetrack.engine.run import Run

GROUPS = [
    {"name": "a", "count": 30, "comm_radius": 8.0},
    {"name": "b", "count": 10, "comm_radius": 14.0, "robot_motion": "lawnmower"},
]
CASES = [
    ({}, Kernel.LEAN),
    ({"protocol": "flood", "robot_motion": "lawnmower"}, Kernel.LEAN),
    ({"n_targets": 3}, Kernel.OPTIONS),
    ({"link_success": 0.5}, Kernel.OPTIONS),
    ({"groups": GROUPS}, Kernel.OPTIONS),
    ({"groups": [{"name": "a", "count": 4}, {"name": "b", "count": 4}]}, Kernel.LEAN),
    ({"map_name": "cave"}, Kernel.MAP),
    ({"map_name": "cave", "n_targets": 2}, Kernel.MAP),
]


@pytest.mark.parametrize(("fields", "kernel"), CASES, ids=[str(c[0])[:40] for c in CASES])
def test_the_plan_picks_the_kernel_and_the_run_follows_it(fields, kernel):
    sc = make_scenario({"duration": 2.0, **fields})
    plan = plan_run(sc)
    assert plan.kernel is kernel
    run = Run(sc, 1, 0, 0, False)
    assert run.plan == plan
    assert run.kernel is kernel.function
    assert (run.settings.cells_per_side, run.settings.cell_size) == (
        plan.cells_per_side,
        plan.cell_size,
    )
    assert run.plan.turning == any(g.robot_motion != "lawnmower" for g in sc.team_groups)


def test_the_plan_chooses_by_freshness_where_it_pays():
    small = make_scenario(duration=2.0)  # N = 40
    assert plan_run(small).by_freshness
    assert Run(small, 1, 0, 0, False).settings.by_freshness
    sparse = small.replace(n_robots=80, arena_side=200.0)
    assert not plan_run(sparse).by_freshness
    assert not Run(sparse, 1, 0, 0, False).settings.by_freshness
    dense = sparse.replace(arena_side=50.0, comm_radius=20.0)  # 2 disks fill the arena
    assert plan_run(dense).by_freshness
    assert not plan_run(dense.replace(n_robots=2000)).by_freshness  # the sort's worst case
    for other in ({"protocol": "flood"}, {"protocol": "none"}):
        assert not plan_run(small.replace(**other)).by_freshness, other
    assert plan_run(small.replace(map_name="cave")).by_freshness
    for option in (  # an exchange that is not the pairs within one r_c, a logged one, or
        {"n_targets": 2},  # several targets, where one walk per target would cost more
        {"link_success": 0.5},
        {"failure_rate": 0.01},
        {"map_name": "cave", "line_of_sight": True},
        {"groups": GROUPS},
    ):
        assert not plan_run(small.replace(**option)).by_freshness, option
    assert not plan_run(small, contacts=100).by_freshness


def test_the_plan_tests_every_pair_of_a_small_team():
    small = make_scenario(duration=2.0, n_robots=engine_plan.EVERY_PAIR_TEAM)
    assert plan_run(small).every_pair and plan_run(small.replace(protocol="flood")).every_pair
    assert Run(small, 1, 0, 0, False).settings.every_pair
    assert not plan_run(small.replace(n_robots=engine_plan.EVERY_PAIR_TEAM + 1)).every_pair
    assert not plan_run(small.replace(n_targets=2)).every_pair  # the options' kernel


def test_a_contact_log_takes_the_options_kernel():
    sc = make_scenario(duration=2.0)
    assert plan_run(sc, contacts=100).kernel is Kernel.OPTIONS
    assert Run(sc, 1, 0, 0, False, contacts=100).kernel is Kernel.OPTIONS.function


def test_large_teams_are_kept_in_cell_order_by_the_plan(monkeypatch):
    monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 10)
    sc = make_scenario(duration=2.0, n_robots=40)
    plan = plan_run(sc)
    assert plan.kernel is Kernel.SORTED and plan.sorting and plan.turns_by_id
    assert plan.skin > 0 and plan.cell_size >= sc.comm_radius + plan.skin
    options = plan_run(sc.replace(n_targets=2))
    assert options.kernel is Kernel.OPTIONS and options.sorting and options.skin == 0.0
    assert not plan_run(sc, replay=True).sorting


def _allocated(run: Run) -> int:
    """Bytes of the run's per-robot arrays: team, estimates, scratch and the cell grid
    (not the map's arrays, which do not grow with N), with the reorder's spares."""
    arrays = list(run.team) + list(run.estimates)
    work = run.work._asdict()
    for name in ("occupied", "clearance", "route_points", "route_arc", "route_first", "guide"):
        work.pop(name)
    arrays += list(work.values())
    if run._reorder is not None:  # robots kept in cell order
        arrays += list(run._reorder.spare.values())
    return sum(a.nbytes for a in arrays)


BIG_GROUPS = [{**GROUPS[0], "count": 3000}, {**GROUPS[1], "count": 1000}]


@pytest.mark.parametrize(
    "fields",
    [
        {"n_robots": 4000},
        {"n_robots": 4000, "n_targets": 4},
        {"groups": BIG_GROUPS},
        {"groups": BIG_GROUPS, "n_targets": 2},
    ],
    ids=["base", "K=4", "groups", "groups,K=2"],
)
@pytest.mark.parametrize("sorting", [False, True], ids=["by-id", "cell-order"])
def test_memory_estimate_counts_what_the_run_allocates(fields, sorting, monkeypatch):
    if sorting:
        monkeypatch.setattr(engine_plan, "SORT_THRESHOLD", 1)
    sc = make_scenario({"duration": 1.0, "arena_side": 1000.0, **fields})
    run = Run(sc, 1, 0, 0, False)
    run.advance(sc.n_steps)
    if sorting:
        run._sort()  # the second sort fills the reorder's spares
    actual = _allocated(run)
    estimate = (
        robot_bytes(sc.n_targets, groups=sc.groups is not None, sorting=run.plan.sorting)
        * sc.n_robots
    )
    assert actual <= estimate <= 1.35 * actual, (actual, estimate)
    assert run_bytes(sc) >= estimate


def test_memory_estimate_of_runs_sharing_draws_counts_the_start_and_the_record():
    """simulate_protocols holds the shared team at t = 0 beside each run's own, and the
    first run's recorded motion."""
    sc = make_scenario(duration=5.0)
    run = Run(sc, 1, 0, 0, False, record_motion=True)
    held = run.acc.positions.nbytes + sum(array.nbytes for array in run.team)
    assert run_bytes(sc, shared=True) - run_bytes(sc) >= held
    walking = make_scenario(duration=5.0, robot_motion="rendezvous")  # records nothing
    team = Run(walking, 1, 0, 0, False).team
    extra = run_bytes(walking, shared=True) - run_bytes(walking)
    assert sum(array.nbytes for array in team) <= extra < held


def test_the_field_list_is_the_containers():
    assert [f.name for f in TEAM_FIELDS] == list(
        Run(make_scenario(duration=1.0), 1, 0, 0, False).team._fields
    )
    assert [f.name for f in ESTIMATE_FIELDS] == ["value", "stamp", "hops"]
    sorted_fields = {f.name for f in TEAM_FIELDS if f.sorted}
    assert "pos" in sorted_fields and "prev_pos" not in sorted_fields
    assert np.dtype(next(f for f in TEAM_FIELDS if f.name == "robot_id").dtype) == np.int64


# ---- what a scenario's runs share (kinetrack.engine.memo) ------------------------------

BLANK_CASES = [
    {},
    {"robot_motion": "lawnmower", "prior": "uniform"},
    {"groups": GROUPS, "n_targets": 2, "link_success": 0.7},
    {"map_name": "cave", "prior": "briefed"},
]


@pytest.mark.parametrize("fields", BLANK_CASES, ids=[str(f)[:40] for f in BLANK_CASES])
def test_a_run_after_others_of_its_scenario_is_the_run_alone(fields):
    """Later runs of a scenario start from copies of its first run's blank arrays: a run
    that follows others (which wrote into their own arrays) gives exactly what the same
    run gives on a scenario object of its own, its arrays built afresh."""
    from kinetrack import simulate_run

    sc = make_scenario({"duration": 3.0, **fields})
    for replicate in (1, 2):
        simulate_run(sc, seed=5, replicate=replicate)
    again = simulate_run(sc, seed=5, replicate=1).metrics
    alone = simulate_run(make_scenario({"duration": 3.0, **fields}), seed=5, replicate=1)
    assert list(again) == list(alone.metrics)
    for name, value in alone.metrics.items():
        assert again[name] == value or (np.isnan(again[name]) and np.isnan(value)), name


def test_fresh_arrays_are_new_copies_of_one_blank_per_scenario_and_key():
    from kinetrack.engine.memo import BLANK_ENTRIES, fresh_arrays

    builds = []

    def build(size=3):
        builds.append(size)
        return {"a": np.arange(size, dtype=np.int64), "b": np.zeros((size, 2))}

    sc, other = make_scenario(), make_scenario()
    first = fresh_arrays(sc, ("test",), 3, build)
    first["a"][:] = -7  # a run writes into its arrays
    second = fresh_arrays(sc, ("test",), 3, build)
    np.testing.assert_array_equal(second["a"], np.arange(3))
    assert second["b"].shape == (3, 2) and second["b"].dtype == np.float64
    assert second["a"] is not first["a"] and len(builds) == 1
    fresh_arrays(other, ("test",), 3, build)  # another scenario object: its own blank
    fresh_arrays(sc, ("test", 2), 3, build)  # another key
    assert len(builds) == 3
    big = BLANK_ENTRIES + 1
    fresh_arrays(sc, ("big",), big, lambda: build(big))
    fresh_arrays(sc, ("big",), big, lambda: build(big))  # large teams keep no blank
    assert builds[3:] == [big, big]


def test_the_memo_forgets_the_least_recently_used():
    from kinetrack.engine.memo import ScenarioMemo

    memo = ScenarioMemo(2)
    scenarios = [make_scenario() for _ in range(3)]
    built = []
    value = lambda i: lambda: built.append(i) or i  # noqa: E731
    for i, sc in enumerate(scenarios):
        assert memo.get(sc, ("k",), value(i)) == i
    assert memo.get(scenarios[2], ("k",), value(9)) == 2  # kept
    assert memo.get(scenarios[0], ("k",), value(0)) == 0  # forgotten, built again
    assert built == [0, 1, 2, 0]


@pytest.mark.parametrize(
    "fields",
    [{}, {"n_targets": 3, "groups": GROUPS, "link_success": 0.5}, {"map_name": "cave"}],
    ids=["base", "targets,groups,links", "cave"],
)
def test_a_kernel_makes_again_the_containers_whose_fields_it_is_given(fields):
    """The kernels take the containers' fields in a row (kernel_arguments) and make the
    containers again in compiled code (_containers): each field lands where it was."""
    from numba import njit

    from kinetrack.engine.kernels import CONTAINERS, _containers, kernel_arguments
    from kinetrack.engine.state import Draws

    @njit
    def made_again(*parts):
        return _containers(parts)

    sc = make_scenario({"duration": 2.0, **fields})
    run = Run(sc, 1, 0, 0, False, contacts=64)
    draws = Draws(np.arange(2.0 * sc.n_robots).reshape(2, -1), *run._draws[1:])
    given = (run.settings, run.team, run.targets, run.estimates, draws, run.work, run.acc,
             run.contacts)  # fmt: skip
    again = made_again(*kernel_arguments(*given))
    assert [type(c) for c in again] == list(CONTAINERS) == [type(c) for c in given]
    for before, after in zip(given, again, strict=True):
        assert before._fields == after._fields
        for name, value, copy in zip(before._fields, before, after, strict=True):
            if isinstance(value, np.ndarray):  # the same memory, not a copy
                assert copy.shape == value.shape and copy.dtype == value.dtype, name
                assert np.shares_memory(copy, value) or value.size == 0, name
                np.testing.assert_array_equal(copy, value, err_msg=name)
            else:
                assert copy == value, name


def test_the_draws_a_run_does_not_make_are_one_placeholder_that_no_run_writes():
    from kinetrack.engine.memo import BLANK_ENTRIES

    sc = make_scenario(duration=3.0, robot_motion="lawnmower")  # no turns, no sensing noise
    first, second = Run(sc, 1, 0, 0, False), Run(sc, 1, 0, 1, False)
    assert first._draws.turns is second._draws.turns
    assert first._draws.observation is second._draws.observation
    first.advance(sc.n_steps)
    assert not first._draws.turns.any() and not first._draws.observation.any()
    big = sc.replace(n_robots=BLANK_ENTRIES + 1)  # a large team holds no blank
    assert Run(big, 1, 0, 0, False)._draws.turns is not Run(big, 1, 0, 1, False)._draws.turns


@pytest.mark.parametrize(
    "groups",
    [
        None,
        [
            {"name": "near", "count": 7, "sense_radius": 3.0, "robot_motion": "lawnmower"},
            {"name": "far", "count": 5, "sense_radius": 9.0, "robot_motion": "lawnmower"},
        ],
    ],
    ids=["one radius", "two radii"],
)
def test_mowers_offsets_are_the_draws_below_each_robots_own_bound(groups):
    from kinetrack.engine.state import initial_team
    from kinetrack.random import RunStreams

    sc = make_scenario(robot_motion="lawnmower", n_robots=12, groups=groups)
    team = initial_team(sc, RunStreams.for_run(7, 1, 2))
    rng = RunStreams.for_run(7, 1, 2).robot_init
    rng.integers(0, 2, sc.n_robots)  # the lanes' axes come first
    bound = np.minimum(2.0 * team.sense_radius, sc.arena_side)
    np.testing.assert_array_equal(team.lane_offset, rng.uniform(0.0, bound, sc.n_robots))


def test_a_summary_before_the_window_is_nan_and_after_it_numbers():
    import math

    from kinetrack import iterate_run

    sc = make_scenario(duration=10.0, steady_fraction=0.5)
    for run in iterate_run(sc, seed=1):
        if run.step == 3:  # the window starts at step 51
            with np.errstate(invalid="ignore", divide="ignore"):
                early = run.metrics()
            assert math.isnan(early["error"]) and math.isnan(early["aoi"]), early
            assert early["coverage"] == sc.coverage
    late = run.metrics()
    assert all(type(value) is float for value in late.values()), late
    assert 0.0 <= late["error"] <= 1.0
