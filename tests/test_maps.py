"""The map layer: rasterised obstacles, map files, bundled generators and line of sight
against a plain-numpy reference (dense sampling along each segment)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from kinetrack.errors import ConfigError
from kinetrack.maps import MAP_NAMES, OccupancyMap, bundled_map, from_rectangles, load_map
from kinetrack.models.sight import segment_clear, segments_clear

SAMPLES = 4000


def dense_clear(occupied, resolution, start, end):
    """Plain-numpy reference: sample the segment densely; clear when no sample lies in an
    occupied cell. Returns (clear, step) with step the sampling step [m]."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    points = start[None, :] + t[:, None] * (end - start)[None, :]
    rows, cols = occupied.shape
    col = np.clip(np.floor(points[:, 0] / resolution).astype(int), 0, cols - 1)
    row = np.clip(np.floor(points[:, 1] / resolution).astype(int), 0, rows - 1)
    step = float(np.hypot(*(end - start))) / (SAMPLES - 1)
    return not occupied[row, col].any(), step


def crossing_length(start, end, row, col, resolution):
    """Length [m] of the segment inside cell (row, col) (Liang-Barsky clipping)."""
    lo = np.array([col, row], dtype=float) * resolution
    hi = lo + resolution
    d = end - start
    t0, t1 = 0.0, 1.0
    for axis in range(2):
        if d[axis] == 0:
            if not lo[axis] <= start[axis] <= hi[axis]:
                return 0.0
            continue
        a = (lo[axis] - start[axis]) / d[axis]
        b = (hi[axis] - start[axis]) / d[axis]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return max(0.0, t1 - t0) * float(np.hypot(*d))


def blocked_by_grazing(occupied, resolution, start, end, step):
    """Whether the segment enters occupied cells only for less than two sampling steps."""
    rows, cols = np.nonzero(occupied)
    lengths = [
        crossing_length(start, end, r, c, resolution) for r, c in zip(rows, cols, strict=True)
    ]
    inside = [length for length in lengths if length > 0]
    return bool(inside) and max(inside) < 2 * step


def test_line_of_sight_against_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    disagreements = 0
    for _ in range(40):
        occupied = rng.random((24, 24)) < 0.25
        resolution = float(rng.uniform(0.5, 3.0))
        side = 24 * resolution
        starts = rng.uniform(0, side, (25, 2))
        ends = rng.uniform(0, side, (25, 2))
        fast = segments_clear(occupied, resolution, starts, ends)
        for s in range(25):
            slow, step = dense_clear(occupied, resolution, starts[s], ends[s])
            if fast[s] == slow:
                continue
            assert not fast[s], "the traversal missed a cell the samples found occupied"
            assert blocked_by_grazing(occupied, resolution, starts[s], ends[s], step)
            disagreements += 1
    assert disagreements <= 10  # grazes of a corner, out of 1000 segments


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_line_of_sight_is_symmetric_and_sees_free_space(map_seed, a, b, c, d):
    rng = np.random.default_rng(map_seed)
    occupied = rng.random((16, 16)) < 0.2
    start, end = np.array([a, b]) * 16.0, np.array([c, d]) * 16.0
    forward = segment_clear(occupied, 1.0, *start, *end)
    assert forward == segment_clear(occupied, 1.0, *end, *start) or blocked_by_grazing(
        occupied, 1.0, start, end, 1e-9
    )
    assert segment_clear(np.zeros_like(occupied), 1.0, *start, *end)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 0.5))
def test_clearance_never_hides_a_wall(map_seed, fill):
    """Every segment shorter than its start cell's clearance is clear, by the traversal
    and by dense sampling; the clearance is zero on occupied cells."""
    rng = np.random.default_rng(map_seed)
    grid = OccupancyMap(rng.random((32, 32)) < fill, float(rng.uniform(0.3, 2.0)))
    clearance = grid.clearance
    assert (clearance[grid.occupied] == 0).all()
    starts = rng.uniform(0, 32 * grid.resolution, (300, 2))
    row, col = grid.cell_of(starts[:, 0], starts[:, 1])
    radius = clearance[row, col] * np.sqrt(rng.random(300))
    angle = rng.uniform(0, 2 * math.pi, 300)
    ends = starts + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    keep = radius > 0
    assert segments_clear(grid.occupied, grid.resolution, starts[keep], ends[keep]).all()
    for start, end in zip(starts[keep][:40], ends[keep][:40], strict=True):
        assert dense_clear(grid.occupied, grid.resolution, start, end)[0]


def test_line_of_sight_by_hand():
    occupied = np.zeros((10, 10), dtype=bool)
    occupied[:, 5] = True  # a wall x in [5, 6]
    assert segment_clear(occupied, 1.0, 0.5, 0.5, 4.5, 9.5)
    assert not segment_clear(occupied, 1.0, 0.5, 0.5, 9.5, 0.5)
    assert not segment_clear(occupied, 1.0, 5.5, 2.0, 5.5, 2.0)  # both ends in the wall
    assert segment_clear(occupied, 1.0, 2.0, 2.0, 2.0, 2.0)  # a point in free space
    occupied[3, 5] = False  # a door
    assert segment_clear(occupied, 1.0, 0.5, 3.5, 9.5, 3.5)


def test_rectangles_rasterise_thin_walls_and_refuse_bad_ones():
    walls = from_rectangles(100.0, [[49.95, 0.0, 50.05, 100.0]])  # 0.1 m, under a cell
    assert walls.resolution == pytest.approx(100 / 512)
    assert not segment_clear(walls.occupied, walls.resolution, 10.0, 30.0, 90.0, 30.0)
    assert walls.components()[1] == 2  # the wall splits the arena
    assert walls.free_area == pytest.approx(100.0**2 - 100.0 * walls.resolution, rel=0.02)
    with pytest.raises(ConfigError, match=r"obstacles\[1\] must satisfy 0 <= x0 < x1 <= 100"):
        from_rectangles(100.0, [[0, 0, 1, 1], [5, 5, 2, 8]])


@pytest.mark.parametrize("name", ["cave", "office"])
def test_generated_maps_are_one_connected_region(name):
    for seed in range(20):
        grid = bundled_map(name, 100.0, seed)
        labels, count = grid.components()
        assert count == 1, (name, seed)
        assert 0.3 < grid.free_area / 100.0**2 < 0.99
        assert grid.occupied[0].all() and grid.occupied[-1].all()  # walled in


def test_bundled_names_and_open():
    open_map = bundled_map("open", 80.0)
    assert open_map.free_area == pytest.approx(6400.0)
    assert open_map.longest_free_distance() == pytest.approx(80.0 * math.sqrt(2))
    with pytest.raises(ConfigError, match="map must be one of open, cave, office.*'cave'"):
        bundled_map("caev", 80.0)
    assert set(MAP_NAMES) == {"open", "cave", "office"}


def test_free_space_sampling_and_longest_distance(seed):
    grid = bundled_map("cave", 100.0, seed % 100)
    points = grid.sample_free(np.random.default_rng(seed), 20_000)
    assert grid.is_free(points[:, 0], points[:, 1]).all()
    block = np.ones((10, 10), dtype=bool)
    block[2:4, 3:7] = False  # a free 4 x 2 block of 2 m cells
    assert OccupancyMap(block, 2.0).longest_free_distance() == pytest.approx(math.hypot(8, 4))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 14), st.integers(1, 14), st.floats(0.0, 1.0), st.integers(0, 2**31),
    st.sampled_from([0.1, 0.5, 2.0]),
)  # fmt: skip
def test_longest_free_distance_is_the_brute_force_one(rows, cols, share, seed, resolution):
    """d_max from each row's outermost free cells (maps/grid.py) is, bit for bit, the
    farthest pair of corners of free cells found by brute force (tests/naive_maps.py)."""
    from naive_maps import longest_free_distance

    occupied = np.random.default_rng(seed).random((rows, cols)) < share
    grid = OccupancyMap(occupied, resolution)
    if occupied.all():
        assert grid.longest_free_distance() == 0.0
    else:
        assert grid.longest_free_distance() == longest_free_distance(occupied, resolution)


def test_ros_map_server_files(tmp_path):
    pixels = np.full((4, 6), 254, dtype=np.uint8)  # free
    pixels[0, :] = 0  # the top row occupied
    pixels[2, 2] = 205  # unknown (between the thresholds): counts as occupied
    Image.fromarray(pixels).save(tmp_path / "floor.pgm")
    (tmp_path / "floor.yaml").write_text(
        "image: floor.pgm\nresolution: 0.5\norigin: [-1.0, -2.0, 0.0]\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n"
    )
    grid = load_map(tmp_path / "floor.yaml")
    assert grid.extent == (3.0, 2.0)
    assert grid.occupied[-1].all() and not grid.occupied[0].any()  # flipped: row 0 is y = 0
    assert grid.occupied[1, 2]
    for mode in ("trinary", "scale"):  # the same free cells
        (tmp_path / "mode.yaml").write_text(f"image: floor.pgm\nresolution: 0.5\nmode: {mode}\n")
        assert np.array_equal(load_map(tmp_path / "mode.yaml").occupied, grid.occupied)
    # thresholds that overlap: map_server marks occupied first (above 0.1), then free
    (tmp_path / "overlap.yaml").write_text(
        "image: floor.pgm\nresolution: 0.5\noccupied_thresh: 0.1\nfree_thresh: 0.9\n"
    )
    overlap = load_map(tmp_path / "overlap.yaml")  # 205 is occupancy 0.196 > 0.1: occupied
    assert overlap.occupied[1, 2] and overlap.occupied[-1].all() and not overlap.occupied[0].any()
    (tmp_path / "negated.yaml").write_text("image: floor.pgm\nresolution: 0.5\nnegate: 1\n")
    assert load_map(tmp_path / "negated.yaml").occupied[0].all()
    (tmp_path / "turned.yaml").write_text("image: floor.pgm\nresolution: 1\norigin: [0, 0, 1.5]\n")
    with pytest.raises(ConfigError, match="origin yaw must be 0"):
        load_map(tmp_path / "turned.yaml")
    (tmp_path / "lost.yaml").write_text("image: nowhere.pgm\nresolution: 1\n")
    with pytest.raises(ConfigError, match="does not exist"):
        load_map(tmp_path / "lost.yaml")
    np.save(tmp_path / "grid.npy", np.array([[1, 1], [0, 0]]))
    assert load_map(tmp_path / "grid.npy", resolution=2.0).occupied[1].all()
    with pytest.raises(ConfigError, match="map_resolution is required for grid.npy"):
        load_map(tmp_path / "grid.npy")
    with pytest.raises(ConfigError, match="map_resolution must be > 0"):
        load_map(tmp_path / "grid.npy", resolution=-1.0)


def _map_server_free(shade: np.ndarray) -> np.ndarray:
    """map_server's free cells from shades on 0-1 (1 white), thresholds 0.65 and 0.196."""
    occupancy = 1.0 - shade
    return (occupancy < 0.196) & ~(occupancy > 0.65)


@pytest.mark.parametrize("depth", ["pgm16", "png16", "pgm1000"])
def test_a_16_bit_map_reads_its_greys_not_clipped_to_white(tmp_path, depth):
    """An unknown grey (0.7 of full range) or a mid grey of a 16-bit map is not free;
    read as 8-bit, every value past 255 was white, so unknown space became free."""
    shade = np.array([[0.0, 0.7, 254 / 255, 1.0], [0.45, 0.5, 0.79, 0.81]])
    top = 1000 if depth == "pgm1000" else 65535
    values = np.round(shade * top).astype(">u2")
    if depth == "png16":
        Image.fromarray(values.astype(np.uint16)).save(tmp_path / "m.png")
    else:
        with open(tmp_path / "m.pgm", "wb") as handle:
            handle.write(b"P5\n4 2\n%d\n" % top + values.tobytes())
    image = "m.png" if depth == "png16" else "m.pgm"
    (tmp_path / "m.yaml").write_text(f"image: {image}\nresolution: 1\n")
    grid = load_map(tmp_path / "m.yaml")
    want = _map_server_free(np.round(shade * top) / top)
    assert np.array_equal(~grid.occupied[::-1], want), (~grid.occupied[::-1], want)
    assert want.tolist() == [[False, False, True, True], [False, False, False, True]]


def test_a_colour_map_is_read_by_the_mean_of_its_channels(tmp_path):
    """map_server averages red, green and blue (alpha aside): yellow (255, 255, 0) has shade
    2/3, between the thresholds, so it is not free; by luma it was 0.89 and free."""
    colours = np.array(
        [[[255, 255, 0, 255], [255, 255, 255, 0], [0, 255, 0, 255], [250, 250, 250, 255]]],
        dtype=np.uint8,
    )
    for mode, name in (("RGBA", "c.png"), ("RGB", "c3.png"), ("P", "cp.png")):
        picture = Image.fromarray(colours, "RGBA")
        picture = picture if mode == "RGBA" else picture.convert("RGB")
        (picture.quantize() if mode == "P" else picture).save(tmp_path / name)
        grid = load_map(tmp_path / name, resolution=1.0)
        want = _map_server_free(colours[..., :3].mean(axis=2) / 255)
        assert np.array_equal(~grid.occupied[::-1], want), mode
        assert want.tolist() == [[False, True, False, True]]


@pytest.mark.parametrize("radius", [5.0, 10.0, 30.0])
def test_box_factor_of_an_empty_map_is_the_square_s(radius):
    from kinetrack.theory import finite_box_factor

    grid = OccupancyMap(np.zeros((50, 50), dtype=bool), 2.0)
    assert grid.box_factor(radius) == pytest.approx(finite_box_factor(radius, 100.0), abs=0.005)
    walled = np.zeros((50, 50), dtype=bool)
    walled[:, 25:] = True  # the left half: a 50 x 100 box, whose own factor is smaller
    half = OccupancyMap(walled, 2.0).box_factor(radius)
    assert half < grid.box_factor(radius)


def test_map_geometry_and_onset_check_on_known_rates():
    import pandas as pd

    from kinetrack.analysis.maps import map_geometry, onset_rate_check

    runs = pd.DataFrame(
        {
            "map_name": ["open", "open", "cave", "cave"],
            "map_seed": [0, 0, 0, 0],
            "arena_side": 100.0,
            "comm_radius": 10.0,
            "robot_speed": 1.0,
            "n_robots": [10, 20, 10, 20],
        }
    )
    geo = map_geometry(runs)
    cave = bundled_map("cave", 100.0, 0)
    assert geo["free_area"].tolist()[:2] == [1e4, 1e4]
    assert geo["free_area"].iloc[2] == pytest.approx(cave.free_area)
    assert geo["box_factor"].iloc[3] == cave.box_factor(10.0)
    lemma = 8 * 10.0 / (np.pi * geo["free_area"])
    geo["pair_encounter_rate"] = lemma * geo["box_factor"] * np.array([1.0, 1.0, 1.2, 1.2])
    geo["layout"] = geo["map_name"]
    check = onset_rate_check(geo).set_index("layout")
    assert check.loc["open", "ratio_measured"] == pytest.approx(1.0)
    assert check.loc["cave", "ratio_measured"] == pytest.approx(1.2)
    assert check.loc["cave", "ratio_square"] == pytest.approx(
        1.2 * cave.box_factor(10.0) / check.loc["cave", "box_factor_square"]
    )
