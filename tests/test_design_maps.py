"""Design tools on maps: the animation and the diagnose plot draw the floor plan, and
logged tracks replay on a map with line of sight."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from kinetrack.config import make_scenario
from kinetrack.replay.tracks import analyze_tracks, write_tracks
from test_design import engine_tracks


def test_animation_and_regime_plot_draw_the_map(tmp_path, cli, seed):
    """On a map, the animation's arena shows the walls and draws only links in sight;
    diagnose --plot puts the floor plan in the corner of the regime map."""
    from kinetrack.animation.simulation import _figure, record_frames, run_title
    from kinetrack.models.sight import segments_clear

    wall = [[48.0, 0.0, 52.0, 100.0]]
    sc = make_scenario(duration=4.0, n_robots=60, obstacles=wall, line_of_sight=True)
    frames = record_frames(sc, seed, every=10)
    blind = record_frames(sc.model_copy(update={"line_of_sight": False}), seed, every=10)
    assert sum(map(len, frames["links"])) < sum(map(len, blind["links"]))
    for links in frames["links"]:
        if len(links):
            grid = sc.occupancy
            assert segments_clear(grid.occupied, grid.resolution, links[:, 0], links[:, 1]).all()
    fig, _, _ = _figure(sc, frames, dpi=60)
    assert fig.axes[0].get_images(), "the floor plan is drawn under the robots"
    title = fig._suptitle.get_text()  # says where it ran, and how its error is measured
    assert "L = 100 m (1 obstacle, line of sight)" in title, title
    assert any(ax.get_ylabel() == r"team error [$d_{\max}$]" for ax in fig.axes)
    assert "(cave map)" in run_title(make_scenario(map_name="cave"))
    config = tmp_path / "cave.toml"
    config.write_text('map_name = "cave"\nn_robots = 30\n')
    plot = tmp_path / "cave.png"
    code, out, err = cli("diagnose", "--config", str(config), "--plot", str(plot))
    assert code == 0, err
    assert "note: surrogate, fitted on empty arenas" in out
    with Image.open(plot) as image:
        image.verify()


def test_tracks_replay_on_a_map_with_line_of_sight(tmp_path, cli, seed):
    """Tracks logged in a map's world frame, replayed with --map, give the engine's own
    line-of-sight run on that map; a sample outside the map is refused."""
    from kinetrack.maps import bundled_map

    grid = bundled_map("cave", 100.0, 3)
    origin = (-10.0, 5.0)
    image = np.where(grid.occupied, 0, 254).astype(np.uint8)[::-1]
    Image.fromarray(image).save(tmp_path / "cave.pgm")
    (tmp_path / "cave.yaml").write_text(
        f"image: cave.pgm\nresolution: {grid.resolution!r}\norigin: [{origin[0]}, {origin[1]}, 0]\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\n"
    )
    sc = make_scenario(
        duration=30.0, n_robots=25, map_file=str(tmp_path / "cave.yaml"), line_of_sight=True
    )
    assert (sc.occupancy.occupied == grid.occupied).all()
    times, robots, target, metrics = engine_tracks(sc, seed)
    path = tmp_path / "log.csv"
    write_tracks(path, times, robots + np.array(origin), target + np.array(origin), "T")
    scenario, result, _ = analyze_tracks(
        path, "T", {"target_speed": 2.0, "robot_speed": 2.0}, dt=0.1,
        map_file=tmp_path / "cave.yaml",
    )  # fmt: skip
    assert scenario.line_of_sight and scenario.occupancy is not None
    for name in ("error", "aoi", "informed_fraction", "neighbors", "encounter_rate"):
        assert result.metrics[name] == pytest.approx(metrics[name], rel=1e-12, abs=1e-12), name
    blind = analyze_tracks(path, "T", {"target_speed": 2.0}, dt=0.1)[1]  # no map: disks
    assert blind.metrics["informed_fraction"] >= result.metrics["informed_fraction"]
    code, out, err = cli(
        "tracks", str(path), "--target-id", "T", "--map", str(tmp_path / "cave.yaml")
    )
    assert code == 0, err
    assert (
        out.splitlines()[0]
        == "replay of log.csv: 25 robots, 30 s, dt = 0.1 s, on cave.yaml (line of sight)"
    )
    write_tracks(path, times, robots, target, "T")  # not shifted: some samples fall off
    code, _, err = cli(
        "tracks", str(path), "--target-id", "T", "--map", str(tmp_path / "cave.yaml")
    )
    assert code == 2 and "outside the arena" in err and "origin" in err
    assert "of the map cave.yaml; are the positions in that map's frame?" in err
    assert "--arena-side" not in err  # the arena is the map's, not a flag to omit


def test_tracks_map_errors_name_the_flags(tmp_path, cli):
    """Bad maps for tracks get one line naming the command's own flag, exit status 2."""
    from kinetrack.replay.tracks import write_tracks as write

    Image.fromarray(np.full((20, 20), 254, np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "bad.yaml").write_text("image: m.pgm\nresolution: 5\norigin: [a, 0, 0]\n")
    (tmp_path / "ok.yaml").write_text("image: m.pgm\nresolution: 5\n")
    rng = np.random.default_rng(1)
    positions = rng.uniform(10, 90, (11, 3, 2))
    write(tmp_path / "log.csv", np.arange(11) * 0.1, positions, positions[:, 0] + 1, "T")
    for extra, needle in (
        (["--map", str(tmp_path / "m.pgm")], "--map-resolution is required for m.pgm"),
        (["--map", str(tmp_path / "m.pgm"), "--map-resolution", "-3"], "--map-resolution must"),
        (["--map", str(tmp_path / "nope.yaml")], "--map "),
        (["--map", str(tmp_path / "bad.yaml")], "origin must be [x, y, yaw]"),
        (["--map", str(tmp_path / "ok.yaml"), "--arena-side", "50"], "--arena-side must equal"),
    ):
        code, _, err = cli("tracks", str(tmp_path / "log.csv"), "--target-id", "T", *extra)
        assert code == 2 and needle in err and err.count("\n") == 1, (extra, err)
    code, _, err = cli("tracks", str(tmp_path / "log.csv"), "--target-id", "T", "--map",
                       str(tmp_path / "ok.yaml"))  # fmt: skip
    assert code == 0, err
