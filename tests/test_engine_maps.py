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


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rectangles, st.integers(0, 2**31), st.sampled_from(["crw", "billiard", "waypoint"]))
def test_movers_never_enter_an_obstacle(boxes, seed, target_motion):
    obstacles = [[x, y, min(x + w, 100.0), min(y + h, 100.0)] for x, y, w, h in boxes]
    try:
        sc = make_scenario(
            n_robots=30, duration=30.0, obstacles=obstacles, target_motion=target_motion,
            robot_speed=3.0, map_resolution=0.5,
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
            {"map_name": "cave", "robot_motion": "lawnmower"},
            "robot_motion must be 'crw' with a map",
        ),
        (
            {
                "map_name": "cave",
                "groups": [{"name": "a", "count": 3, "robot_motion": "rendezvous"}],
            },
            "robot_motion must be 'crw' with a map",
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
