"""The engine on a map: movers never enter obstacles and stay in their region, an empty
map is the empty arena value for value, line of sight gates links and sensing, and map
fields are checked at the edge."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinetrack.config import ConfigError, make_scenario
from kinetrack.engine.run import Run
from kinetrack.engine.simulate import simulate_run

WALL = [[48.0, 0.0, 52.0, 100.0]]  # no door: two regions


def positions_over_time(scenario, seed, steps):
    run = Run(scenario, seed, 0, 0, False, None, 0, False)
    seen = [run.state.pos.copy()]
    for _ in range(steps):
        run.advance(1)
        seen.append(run.state.pos.copy())
    return np.stack(seen), run


rectangles = st.lists(
    st.tuples(
        st.floats(0.0, 90.0), st.floats(0.0, 90.0), st.floats(0.5, 30.0), st.floats(0.5, 30.0)
    ),
    min_size=1,
    max_size=6,
)


MIXED = [
    {"name": "walkers", "count": 10, "robot_motion": "crw"},
    {"name": "mowers", "count": 10, "robot_motion": "lawnmower"},
    {"name": "meeters", "count": 10, "robot_motion": "rendezvous"},
]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    rectangles,
    st.integers(0, 2**31),
    st.sampled_from(["crw", "billiard", "waypoint"]),
    st.sampled_from(["crw", "lawnmower", "rendezvous", "mixed"]),
)
def test_movers_never_enter_an_obstacle(boxes, seed, target_motion, robot_motion):
    obstacles = [[x, y, min(x + w, 100.0), min(y + h, 100.0)] for x, y, w, h in boxes]
    team = {"groups": MIXED} if robot_motion == "mixed" else {"robot_motion": robot_motion}
    try:
        sc = make_scenario(
            n_robots=30, duration=30.0, obstacles=obstacles, target_motion=target_motion,
            robot_speed=3.0, map_resolution=0.5, prior="briefed", tau_fresh=1e6, **team,
        )  # fmt: skip
    except ConfigError:  # obstacles that leave no free cell
        return
    grid = sc.occupancy
    path, run = positions_over_time(sc, seed, sc.n_steps)
    assert grid.is_free(path[..., 0], path[..., 1]).all()
    labels, _ = grid.components()
    rows, cols = grid.cell_of(path[..., 0], path[..., 1])
    regions = labels[rows, cols]
    assert (regions == regions[0]).all()  # every robot stays in its region
    steps = np.hypot(*np.diff(path, axis=0).transpose(2, 0, 1))
    assert steps.max() <= 3.0 * sc.dt * (1 + 1e-9)  # never faster than v: no jumps
    target = run.targets.pos[0]
    assert grid.is_free(target[:, 0], target[:, 1]).all()
    target_region = labels[grid.cell_of(target[:, 0], target[:, 1])]
    assert (target_region == target_region[0]).all()


def test_an_empty_map_is_the_empty_arena(seed):
    plain = simulate_run(make_scenario(duration=40.0), seed)
    for fields in (
        {"obstacles": []},
        {"map_name": "open"},
        {"obstacles": [], "line_of_sight": True},
    ):
        mapped = simulate_run(make_scenario(duration=40.0, **fields), seed)
        assert mapped.metrics == plain.metrics


def test_a_wall_without_a_door_splits_the_team(seed):
    sc = make_scenario(n_robots=40, duration=60.0, obstacles=WALL, line_of_sight=True)
    path, run = positions_over_time(sc, seed, sc.n_steps)
    side = path[0, :, 0] > 50.0
    assert ((path[..., 0] > 50.0) == side[None, :]).all()  # nobody crosses
    target_side = run.targets.pos[0, 0, 0] > 50.0
    informed = run.state.stamp >= 0
    assert not informed[side != target_side].any()  # sight stops fixes and links
    assert informed[side == target_side].any()


def test_radio_passes_walls_without_line_of_sight(seed):
    blind = simulate_run(make_scenario(duration=100.0, obstacles=WALL), seed).metrics
    sighted = simulate_run(
        make_scenario(duration=100.0, obstacles=WALL, line_of_sight=True), seed
    ).metrics
    assert blind["onsets"] == sighted["onsets"]  # contacts are geometric either way
    assert sighted["informed_fraction"] < blind["informed_fraction"]


def test_coverage_and_d_max_on_a_map():
    sc = make_scenario(obstacles=[[0.0, 0.0, 50.0, 100.0]], map_resolution=1.0)
    assert sc.occupancy.free_area == pytest.approx(5000.0)
    assert sc.coverage == pytest.approx(40 * np.pi * 100.0 / 5000.0)
    assert sc.d_max == pytest.approx(np.hypot(50.0, 100.0))


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"obstacles": [[5, 5, 2, 8]]}, r"obstacles\[0\] must satisfy 0 <= x0 < x1 <= 100"),
        ({"obstacles": [[0, 0, 1, 1]], "map_name": "cave"}, "give one of obstacles, map_name"),
        (
            {
                "obstacles": [[40, 40, 60, 60]],
                "robot_motion": "rendezvous",
                "rendezvous_point": [50, 50],
            },
            r"rendezvous_point must lie in free space on the map \(got \[50, 50\]",
        ),
        ({"map_name": "caev"}, "map_name"),
        ({"map_file": "no/such/map.yaml"}, "does not exist"),
        ({"map_resolution": 0}, "map_resolution must be > 0"),
        ({"obstacles": [[0, 0, 100, 100]]}, "the map must have free space"),
        ({"line_of_sight": 1}, "line_of_sight"),
    ],
)
def test_map_fields_are_checked_at_the_edge(fields, message):
    with pytest.raises(ConfigError, match=message) as info:
        make_scenario(**fields)
    assert "\n" not in str(info.value)


def test_map_files_set_the_arena(tmp_path):
    grid = np.zeros((40, 40), dtype=np.uint8)
    grid[:, 20] = 1
    np.save(tmp_path / "wall.npy", grid)
    sc = make_scenario(map_file=str(tmp_path / "wall.npy"), map_resolution=2.0)
    assert sc.arena_side == 80.0 and sc.occupancy.components()[1] == 2
    with pytest.raises(ConfigError, match="arena_side must equal the map's extent 80"):
        make_scenario(map_file=str(tmp_path / "wall.npy"), map_resolution=2.0, arena_side=50.0)
    np.save(tmp_path / "long.npy", np.zeros((10, 20)))
    with pytest.raises(ConfigError, match="map_file must hold a square map"):
        make_scenario(map_file=str(tmp_path / "long.npy"), map_resolution=1.0)


def test_mowers_skip_blocked_stretches_at_their_speed(seed):
    """A mower's route keeps every free stretch of its lanes in its region, in order,
    and it travels it at v_r: per step exactly v_r dt along the route."""
    from kinetrack.models.routes import lawnmower_corners

    sc = make_scenario(
        n_robots=6, duration=40.0, robot_motion="lawnmower", obstacles=[[30, 20, 45, 80]]
    )
    run = Run(sc, seed, 0, 0, False, None, 0, False)
    work, team, grid = run.work, run.team, sc.occupancy
    for i in range(sc.n_robots):
        route = work.route_points[work.route_first[i] : work.route_first[i + 1]]
        assert np.allclose(route[0], route[-1]) and np.allclose(team.pos[i], route[0])
        corners = lawnmower_corners(
            team.lane_axis[i], team.lane_offset[i], team.lane_forward[i], team.lane_count[i],
            sc.arena_side, 2 * sc.sense_radius, team.lane_phase[i],
        )  # fmt: skip
        samples = np.concatenate(
            [
                a + np.linspace(0, 1, 40)[:, None] * (b - a)
                for a, b in zip(corners[:-1], corners[1:], strict=True)
            ]
        )
        free = samples[grid.is_free(samples[:, 0], samples[:, 1])][::7]
        assert free.size  # the obstacle leaves free stretches on every lane pattern
        # every free lane point lies on a segment of the route
        seg_a, seg_b = route[:-1], route[1:]
        d = seg_b - seg_a
        share = np.clip(
            ((free[:, None, :] - seg_a[None]) * d[None]).sum(-1)
            / np.maximum((d**2).sum(-1), 1e-12)[None],
            0,
            1,
        )
        nearest = np.hypot(*(seg_a[None] + share[..., None] * d[None] - free[:, None]).T)
        assert nearest.min(axis=0).max() < 1e-6
    chords = []
    for _ in range(50):
        before = run.team.pos.copy()
        run.advance(1)
        chords.append(np.hypot(*(run.team.pos - before).T))
    chords = np.concatenate(chords)  # a chord is v dt, or shorter across a turn
    assert chords.max() <= sc.robot_speed * sc.dt * (1 + 1e-9)
    assert np.median(chords) == pytest.approx(sc.robot_speed * sc.dt)


def test_grid_routes_are_shortest(seed):
    """A* routes are as short as scipy's Dijkstra over the same 8-neighbour graph, the
    rendezvous guide follows shortest routes too, and other regions are unreachable."""
    from scipy.sparse.csgraph import dijkstra

    from kinetrack.models.routes import grid_route, meeting_guide

    rng = np.random.default_rng(seed)
    occupied = rng.random((30, 30)) < 0.3
    occupied[:, 15] = True  # two sides, never joined
    free = np.flatnonzero(~occupied.ravel())
    goal = int(free[rng.integers(free.size)])
    guide = meeting_guide(occupied, goal)
    cost = np.full(occupied.size, np.inf)
    parent = np.zeros(occupied.size, dtype=np.int64)
    rows, cols = np.divmod(np.arange(occupied.size), 30)
    for start in rng.choice(free, 20, replace=False):
        route = grid_route(occupied, int(start), goal, cost, parent)
        if (start % 30 < 15) != (goal % 30 < 15):
            assert route.size == 0 and guide[start] == -1
            continue
        step = np.hypot(np.diff(rows[route]), np.diff(cols[route]))
        assert set(np.round(step, 6)) <= {1.0, round(np.sqrt(2), 6)}
        chain, cell = [int(start)], int(start)
        while cell != goal:
            cell = int(guide[cell])
            chain.append(cell)
        along = np.hypot(np.diff(rows[chain]), np.diff(cols[chain])).sum()
        assert step.sum() == pytest.approx(along)
    assert np.isinf(cost).all()  # the scratch array is restored
    # independent check: Dijkstra on the dense 8-neighbour graph built here
    n = occupied.size
    weight = np.zeros((n, n))
    for a in free:
        for b in free:
            dr, dc = abs(rows[a] - rows[b]), abs(cols[a] - cols[b])
            if max(dr, dc) == 1 and (
                dr + dc == 1 or not (occupied[rows[a], cols[b]] or occupied[rows[b], cols[a]])
            ):
                weight[a, b] = np.hypot(dr, dc)
    distance = dijkstra(weight, indices=goal)
    for start in rng.choice(free, 10, replace=False):
        route = grid_route(occupied, int(start), goal, cost, parent)
        if route.size:
            length = np.hypot(np.diff(rows[route]), np.diff(cols[route])).sum()
            assert length == pytest.approx(distance[start])


def test_rendezvous_on_a_map_goes_round_walls(seed):
    """Fresh rendezvous robots reach the point by routes round an obstacle, never
    through it; on the far side of a wall with no door they walk at random."""
    blocks = [[40.0, 30.0, 45.0, 100.0], [80.0, 0.0, 82.0, 100.0]]
    sc = make_scenario(
        n_robots=30, duration=150.0, robot_motion="rendezvous", obstacles=blocks,
        prior="briefed", tau_fresh=1e6, rendezvous_point=[20.0, 50.0],
    )  # fmt: skip
    path, _ = positions_over_time(sc, seed, sc.n_steps)
    reach = sc.comm_radius / 2
    beyond = path[0, :, 0] > 82.0
    near = np.hypot(path[-1, :, 0] - 20.0, path[-1, :, 1] - 50.0) <= reach + sc.robot_speed
    assert near[~beyond].all()  # 150 s is enough to go round the block from anywhere
    assert not near[beyond].any() and (path[:, beyond, 0] > 82.0).all()
    assert sc.occupancy.is_free(path[..., 0], path[..., 1]).all()


def test_onsets_on_a_map_follow_the_measured_box_factor(seed):
    """In the cave, pair onsets follow the lemma on the free area times the factor
    measured on the map, not the empty square's (which is 0.88 against the cave's ~0.6)."""
    # Tolerance: 4 standard errors of the mean over replicates. One 3200 s run's ratio
    # spreads by 6% to 10% (seeds differ), so 96 runs give a standard error of 0.6% to 1%
    # and 4 of them stay under 5% of the factor (asserted): a real 5% bias fails.
    from kinetrack import simulate, theory

    sc = make_scenario(map_name="cave", n_robots=20, duration=3200.0)
    replicates = 96
    rates = simulate(sc, replicates=replicates, seed=seed, workers=2)["pair_encounter_rate"]
    lemma = 8 * sc.robot_speed * sc.comm_radius / (np.pi * sc.occupancy.free_area)
    measured = sc.occupancy.box_factor(sc.comm_radius)
    square = float(theory.finite_box_factor(sc.comm_radius, sc.arena_side))
    ratio = rates.mean() / lemma
    se = rates.std(ddof=1) / np.sqrt(replicates) / lemma
    assert 4 * se < 0.05 * measured
    assert abs(ratio - measured) < 4 * se
    assert abs(ratio - measured) < abs(ratio - square)


REFERENCE_CASES = {
    "cave, sight": {"map_name": "cave", "line_of_sight": True},
    "walls, waypoint, flood": {
        "obstacles": [[30, 20, 45, 80], [60, 0, 62, 70]],
        "line_of_sight": True,
        "target_motion": "waypoint",
        "protocol": "flood",
    },
    "office, billiard": {"map_name": "office", "line_of_sight": True, "target_motion": "billiard"},
    "cave, K = 2, p = 0.6": {
        "map_name": "cave",
        "n_targets": 2,
        "link_success": 0.6,
        "line_of_sight": True,
    },  # fmt: skip
    "office, no sight": {"map_name": "office", "map_seed": 5},
}


@pytest.mark.parametrize("case", sorted(REFERENCE_CASES))
def test_engine_matches_the_plain_numpy_reference_on_maps(case, seed):
    """tests/naive.py with tests/naive_maps.py (walls by clipping every cell, not by a
    traversal) agrees with the engine on every metric."""
    import naive

    sc = make_scenario(n_robots=30, sense_radius=10.0, duration=40.0, **REFERENCE_CASES[case])
    informed = 0.0
    for replicate in range(6):  # until a run has sensed the target (it may hide in a room)
        slow, _ = naive.run(sc, seed, 2, replicate)
        fast = simulate_run(sc, seed, 2, replicate).metrics
        for name, value in slow.items():
            assert fast[name] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), name
        informed = slow["informed_fraction"]
        if informed > 0:
            break
    assert informed > 0  # the case exercised sensing and exchange


def test_mower_routes_that_cannot_fit_are_refused(monkeypatch):
    """Routes round many walls hold many points: a team whose routes would not fit in
    memory gets one line naming them, not a crash."""
    monkeypatch.setenv("KINETRACK_MEMORY_LIMIT", "100MB")
    sc = make_scenario(map_name="office", robot_motion="lawnmower", n_robots=400, duration=1.0)
    with pytest.raises(ConfigError, match="routing 400 lawnmower robots on this map needs"):
        simulate_run(sc)


# ------------------------------------------------- the twin's own rules: raster and routes
HOSTILE_RECTANGLES = [
    [[49.0, 0.0, 51.0, 100.0]],  # a wall on cell edges
    [[10.05, 10.05, 10.15, 90.0]],  # thinner than a cell: still blocks
    [[0.0, 0.0, 25.0, 25.0], [25.0, 25.0, 50.0, 50.0]],  # two blocks touching at a corner
    [[33.3, 12.7, 33.31, 12.71], [70.0, 70.0, 100.0, 100.0]],  # a speck; to the edge
    [[20.0, 30.0, 20.001, 60.0]],  # a hairline wall inside one column of cells
]


@pytest.mark.parametrize("obstacles", HOSTILE_RECTANGLES)
@pytest.mark.parametrize("resolution", [1.0, 0.8, 0.25])
def test_obstacles_rasterise_as_clipping_every_cell_says(obstacles, resolution):
    """The twin rasterises by clipping each rectangle to each cell (occupied when the
    overlap has positive area); the engine's grid is the same cell for cell."""
    import naive_maps

    sc = make_scenario(obstacles=obstacles, map_resolution=resolution)
    own = naive_maps.rasterise(obstacles, sc.arena_side, resolution)
    np.testing.assert_array_equal(sc.occupancy.occupied, own)


def test_an_edge_on_a_cell_line_that_division_rounds_past_covers_nothing_beyond():
    """4.3 / 0.1 is 42.99999999999999, but the line between cells 42 and 43 is at
    43 x 0.1 = 4.3: a wall from x = 4.3 covers none of cell 42's interior."""
    import naive_maps

    obstacles = [[4.3, 4.3, 20.0, 30.0]]
    sc = make_scenario(obstacles=obstacles, map_resolution=0.1)
    assert not sc.occupancy.occupied[:, 42].any() and sc.occupancy.occupied[100, 43]
    np.testing.assert_array_equal(
        sc.occupancy.occupied, naive_maps.rasterise(obstacles, sc.arena_side, 0.1)
    )


def _cycle_at(vertices: np.ndarray, phase: float) -> np.ndarray:
    """The closed cycle through ``vertices`` rotated to begin and end at arc ``phase``."""
    arcs = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(vertices, axis=0).T))])
    at = phase % arcs[-1]
    k = int(np.searchsorted(arcs, at, side="right")) - 1
    here = vertices[k] + (at - arcs[k]) / (arcs[k + 1] - arcs[k]) * (vertices[k + 1] - vertices[k])
    return np.concatenate([[here], vertices[k + 1 :], vertices[1 : k + 1], [here]])


MOWER_MAPS = {  # coarse cells keep the twin's plain Dijkstra quick
    "walls": {"obstacles": [[30, 20, 45, 80], [60, 0, 62, 70], [0, 88, 70, 90]]},
    "rooms": {  # a corridor wall with two doors, and a wall in each half
        "obstacles": [
            [0, 49, 20, 51],
            [24, 49, 70, 51],
            [74, 49, 100, 51],
            [33, 0, 35, 49],
            [66, 51, 68, 100],
        ]
    },  # fmt: skip
    "split": {"obstacles": [[48, 0, 52, 100]]},  # two regions: the far one is dropped
}
MOWER_RESOLUTION = {"walls": 1.0, "split": 1.0, "rooms": 1.0}


@pytest.mark.parametrize("case", sorted(MOWER_MAPS))
def test_mower_routes_follow_the_documented_rules(case, seed):
    """The twin builds each mower's route from docs/model.md alone (its own cycle from
    the draw plan, free stretches by clipping, its own regions and Dijkstra): the
    engine's route holds the same stretch points in the same order, and has the same
    length. Which of several shortest joins is taken is left open by the model, so the
    joins are compared by length only."""
    import naive
    import naive_maps
    from kinetrack.random import RunStreams

    options = MOWER_MAPS[case] | (
        {"map_resolution": MOWER_RESOLUTION[case]} if case in MOWER_RESOLUTION else {}
    )
    sc = make_scenario(
        n_robots=12, robot_motion="lawnmower", sense_radius=6.0, duration=1.0, **options
    )
    run = Run(sc, seed, 0, 0, False, None, 0, False)
    points, arc, first = run.work.route_points, run.work.route_arc, run.work.route_first
    rng = RunStreams.for_run(seed, 0, 0).robot_init  # the draw plan, as in naive.simulate
    n = sc.n_robots
    axis = rng.integers(0, 2, n)
    offset = rng.uniform(0, min(2 * sc.sense_radius, sc.arena_side), n)
    forward = np.where(rng.integers(0, 2, n) == 1, 1, -1)
    share = rng.random(n)
    grid = sc.occupancy
    dropped = 0
    for i in range(n):
        vertices = naive.lawnmower_vertices(axis[i], offset[i], forward[i], sc)
        length = np.hypot(*np.diff(vertices, axis=0).T).sum()
        corners = _cycle_at(vertices, share[i] * length)
        stretch_points, route_length = naive_maps.mower_route(
            grid.occupied, grid.resolution, corners
        )
        route = points[first[i] : first[i + 1]]
        assert arc[first[i + 1] - 1] == pytest.approx(route_length, abs=1e-6), i
        centres = np.all(np.isclose((route / grid.resolution) % 1.0, 0.5, atol=1e-9), axis=1)
        ends = route[~centres][: len(stretch_points)]  # then the first point again: closed
        np.testing.assert_allclose(ends, stretch_points, atol=1e-9)
        every = naive_maps.free_stretches(grid.occupied, grid.resolution, corners)
        dropped += sum(len(s) for s in every) - len(stretch_points)
    if case == "split":
        assert dropped > 0  # the case exercised the region rule


def test_rendezvous_routes_on_a_map_are_shortest_by_the_twins_own_dijkstra(seed):
    """Fresh rendezvous robots follow shortest routes to the point (docs: "Rendezvous" on
    a map), checked against the twin's own Dijkstra without choosing among equal routes:
    until a robot is within r_c/2 of the point, every cell it passes is nearer the point
    by the twin's route length than the one before, each step moves at most v_r dt, and
    it arrives no later than its shortest route allows (the route plus the legs inside
    the first and last cells)."""
    import naive_maps

    blocks = [[30, 20, 45, 80], [60, 0, 62, 70], [0, 88, 70, 90]]
    meet = (20.0, 50.0)
    sc = make_scenario(
        n_robots=12, duration=100.0, robot_motion="rendezvous", obstacles=blocks,
        map_resolution=1.0, prior="briefed", tau_fresh=1e6, rendezvous_point=list(meet),
    )  # fmt: skip
    path, _ = positions_over_time(sc, seed, sc.n_steps)
    grid, step = sc.occupancy, sc.robot_speed * sc.dt
    goal = naive_maps.cell_of(meet, grid.resolution, grid.occupied.shape)
    distance = naive_maps.route_distances(grid.occupied, goal)
    assert grid.is_free(path[..., 0], path[..., 1]).all()
    for i in range(sc.n_robots):
        gap = np.hypot(path[:, i, 0] - meet[0], path[:, i, 1] - meet[1])
        arrived = np.flatnonzero(gap <= sc.comm_radius / 2)
        assert arrived.size, i  # 100 s is enough from anywhere on this map
        way = path[: arrived[0] + 1, i]
        moves = np.hypot(*np.diff(way, axis=0).T)
        assert (moves <= step + 1e-9).all(), i
        cells = [naive_maps.cell_of(p, grid.resolution, grid.occupied.shape) for p in way]
        visited = [c for k, c in enumerate(cells) if k == 0 or c != cells[k - 1]]
        lengths = np.array([distance[c] for c in visited])
        assert np.isfinite(lengths).all() and (np.diff(lengths) < 0).all(), i
        # the way it went, up to where it arrived, is no longer than a shortest route
        # between those cells plus the legs inside the first and the last cell
        longest = (lengths[0] - lengths[-1] + 2 * np.sqrt(2)) * grid.resolution
        assert moves.sum() <= longest + 1e-9, i
