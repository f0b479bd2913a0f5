"""Replays in which robots come and go (docs/model.md section 12), against the plain-numpy
twin in ``naive_replay.py``, and a log where everyone is present against today's numbers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import naive_replay
from kinetrack import make_scenario
from kinetrack.config import ConfigError
from kinetrack.engine.run import Run
from kinetrack.replay.tracks import analyze_tracks, write_tracks

HERE = Path(__file__).parent


def simulated_log(n_robots=6, duration=80.0, seed=5, side=40.0):
    """Times (steps + 1,), robots (steps + 1, N, 2) and target (steps + 1, 2) of a run."""
    sc = make_scenario(
        n_robots=n_robots, duration=duration, arena_side=side, comm_radius=8.0, sense_radius=5.0,
        robot_speed=1.5, target_speed=0.8,
    )  # fmt: skip
    run = Run(sc, seed, 0, 0, series=False)
    positions = [run.state.pos.copy()]
    while run.step < sc.n_steps:
        run.advance(1)
        positions.append(run.state.pos.copy())
    return np.arange(sc.n_steps + 1) * sc.dt, np.array(positions), run.target_pos.copy()


def frame_of(times, robots, target, keep=None):
    """A track table; ``keep[i]`` (times,) bool says which samples of robot i are logged."""
    rows = []
    for i in range(robots.shape[1]):
        mask = np.ones(times.size, dtype=bool) if keep is None or i not in keep else keep[i]
        rows.append(
            pd.DataFrame(
                {"t": times[mask], "id": f"r{i}", "x": robots[mask, i, 0], "y": robots[mask, i, 1]}
            )
        )
    rows.append(pd.DataFrame({"t": times, "id": "T", "x": target[:, 0], "y": target[:, 1]}))
    return pd.concat(rows, ignore_index=True)


def samples_of(frame):
    return {
        ident: part[["t", "x", "y"]].to_numpy(float)
        for ident, part in frame.groupby("id", sort=False)
    }


@pytest.fixture(scope="module")
def log():
    return simulated_log()


def _cases(times):
    late = times >= 30.05  # joins late (between grid times)
    gap = (times < 20.0) | (times > 26.0)  # a pause of 6 s > max_gap
    short = (times < 40.0) | (times > 41.5)  # a pause of 1.5 s < max_gap: stays present
    leaves = times <= 55.0  # leaves for good
    nobody = (times < 45.0) | (times > 60.0)
    return {
        "joins late": {1: late},
        "long and short gaps": {2: gap, 3: short},
        "leaves for good": {4: leaves},
        "all absent a while": {i: nobody for i in range(6)},
        "all at once": {1: late, 2: gap, 3: short, 4: leaves},
    }


SETTINGS = [
    {},
    {"protocol": "flood", "link_success": 0.7},
    {"protocol": "oracle"},
    {"protocol": "none"},
    {"obs_noise": 0.5, "estimator": "constant_velocity"},
    {"prior": "uniform", "steady_fraction": 0.8},
]


@pytest.mark.parametrize("case", list(_cases(np.zeros(1))))
@pytest.mark.parametrize("settings", SETTINGS, ids=lambda s: ",".join(s) or "default")
def test_presence_replay_equals_the_twin(tmp_path, log, case, settings):
    times, robots, target = log
    frame = frame_of(times, robots, target, _cases(times)[case])
    path = tmp_path / "log.csv"
    frame.to_csv(path, index=False)
    settings = {"comm_radius": 8.0, "sense_radius": 5.0, **settings}
    scenario, result, tracks = analyze_tracks(path, "T", settings, dt=0.1, series=True, seed=9)
    assert not tracks.everyone_present
    # the twin reads the file back, so both see the same rounded numbers
    want, series = naive_replay.replay(scenario, samples_of(pd.read_csv(path)), "T", seed=9)
    for name, value in want.items():
        got = result.metrics[name]
        if math.isnan(value):
            assert math.isnan(got), name
        else:
            assert got == pytest.approx(value, rel=1e-9, abs=1e-12), name
    np.testing.assert_allclose(result.series, series, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_absent_robots_keep_what_they_hold_and_age(tmp_path):
    """Worked by hand: robot b sits on the target for 2 s, is away from 2 to 8 s, and comes
    back far from it; c is far all along; no exchange. Away, b is not measured (the team
    AoI is c's alone, k s); back, b's fix of t = 2 s has aged: the AoI is
    ((k - 2) + k) / 2 = k - 1 s."""
    rows = [(t, "c", 30.0, 32.0) for t in range(13)] + [(t, "T", 10.0, 10.0) for t in range(13)]
    rows += [(t, "b", 10.0, 10.0) for t in (0, 1, 2)] + [(t, "b", 30.0, 30.0) for t in range(8, 13)]
    path = tmp_path / "log.csv"
    pd.DataFrame(rows, columns=["t", "id", "x", "y"]).to_csv(path, index=False)
    _, result, tracks = analyze_tracks(path, "T", {"protocol": "none"}, dt=1.0, series=True)
    (note,) = tracks.presence
    assert (note.robot, note.gaps, note.first_seen, note.last_seen) == ("b", 1, 0.0, 12.0)
    assert note.share == pytest.approx(8 / 13)
    aoi, present = result.series[:, 0], result.series[:, 3]
    for k in range(3, 8):
        assert (aoi[k - 1], present[k - 1]) == (k, 0.5)
    for k in range(8, 13):
        assert (aoi[k - 1], present[k - 1]) == (k - 1, 1.0)


def test_everyone_present_takes_todays_path(tmp_path, log):
    times, robots, target = log
    path = tmp_path / "log.csv"
    write_tracks(path, times, robots, target, target_id="T")
    _, result, tracks = analyze_tracks(path, "T", {}, series=True)
    assert tracks.everyone_present and tracks.presence == ()
    assert result.metrics["present_fraction"] == 1.0
    assert (result.series[:, 3] == 1.0).all()


def test_todays_numbers_for_logs_where_everyone_is_present(tmp_path):
    """Value for value, the numbers `tracks` gave before robots could come and go."""
    sys_path = str(HERE / "regression")
    import sys

    sys.path.insert(0, sys_path)
    try:
        from tracks_fixture import SETTINGS as FIXTURE_SETTINGS
        from tracks_fixture import make_logs
    finally:
        sys.path.remove(sys_path)
    expected = json.loads((HERE / "regression" / "tracks.json").read_text())
    make_logs(tmp_path)
    for key, want in expected.items():
        name, index, dt = key.split("|")
        _, result, tracks = analyze_tracks(
            tmp_path / name, "target", FIXTURE_SETTINGS[int(index)], dt=float(dt)
        )
        assert tracks.everyone_present
        got = {k: (None if v != v else float(v)) for k, v in result.metrics.items()}
        assert {k: got[k] for k in want} == want, key


def test_a_window_with_nobody_present_is_refused(tmp_path, log):
    times, robots, target = log
    gone = times < 30.0
    frame = frame_of(times, robots, target, {i: gone for i in range(6)})
    path = tmp_path / "log.csv"
    frame.to_csv(path, index=False)
    with pytest.raises(ConfigError, match="no robot is present in the metric window"):
        analyze_tracks(path, "T", {})


def test_max_gap_must_be_positive(tmp_path, log):
    times, robots, target = log
    path = tmp_path / "log.csv"
    write_tracks(path, times, robots, target, target_id="T")
    with pytest.raises(ConfigError, match=r"max_gap must be > 0 and finite \(got -1"):
        analyze_tracks(path, "T", {}, max_gap=-1.0)


# ------------------------------------------------------------------ the command line
@pytest.fixture
def late_log(tmp_path, log):
    """r1 joins at 30.05 s, r4 leaves at 55 s; and r5 has samples before the target's."""
    times, robots, target = log
    keep = _cases(times)["all at once"]
    frame = frame_of(times, robots, target, keep)
    early = pd.DataFrame({"t": [-3.0, -2.0], "id": "r5", "x": [1.0, 1.0], "y": [1.0, 1.0]})
    path = tmp_path / "late.csv"
    pd.concat([early, frame], ignore_index=True).to_csv(path, index=False)
    return path


def test_tracks_says_who_came_and_went(late_log, cli):
    code, out, err = cli("tracks", late_log, "--target-id", "T")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "replay of late.csv: 6 robots, 80 s, dt = 0.1 s"
    assert "r1: present 62% of the replay, first seen at 30.1 s" in out
    assert "r2: present 92% of the replay, absent in 1 gap(s) between samples" in out
    assert "r4: present 69% of the replay, last seen at 55.0 s" in out
    assert "r5: present 100% of the replay, 2 samples outside the target's span" in out
    assert "r3" not in out  # a pause shorter than --max-gap is no absence
    assert "replicates" not in out and "std. error" not in out
    assert "present_fraction" in out and "speeds v_r =" in out and "(measured)" in out


@pytest.mark.parametrize("dt", ["1e-320", "1e-300"])
def test_a_step_too_small_to_count_is_refused_in_one_line(late_log, cli, dt):
    """The log's span over a subnormal dt is inf (and past 2**53 for a tiny one): the step
    count was taken as an int of it, an OverflowError traceback."""
    code, _, err = cli("tracks", late_log, "--target-id", "T", "--dt", dt)
    assert code == 2 and err.startswith("error: late.csv: dt=") and err.count("\n") == 1
    assert "steps, more than 2**53; use a larger --dt" in err


def test_a_bounding_box_past_the_largest_arena_names_the_log_not_a_flag(late_log, cli):
    """One robot logged in another frame puts the samples' box past 1e9 m. The refusal
    said "--arena-side must be <= 1e+09", a flag the user never gave."""
    frame = pd.read_csv(late_log)
    frame.loc[frame["id"] == "r2", "x"] += 1e12
    frame.to_csv(late_log, index=False)
    code, _, err = cli("tracks", late_log, "--target-id", "T")
    assert code == 2 and "--arena-side" not in err and err.count("\n") == 1
    assert err.startswith("error: late.csv: the samples' bounding box is 1e+12 m across")


def test_tracks_says_where_the_target_itself_pauses(tmp_path, log, cli):
    times, robots, target = log
    frame = frame_of(times, robots, target)
    paused = frame[(frame["id"] != "T") | (frame["t"] < 20.0) | (frame["t"] > 32.5)]
    path = tmp_path / "paused.csv"
    paused.to_csv(path, index=False)
    code, out, err = cli("tracks", path, "--target-id", "T")
    assert code == 0, err
    assert (
        "the target: 1 pause(s) longer than --max-gap (2 s) in its log, the longest 12.7 s "
        "(from 19.9 to 32.6 s)"
    ) in out
    code, out, _ = cli("tracks", path, "--target-id", "T", "--json", "--max-gap", "20")
    assert code == 0 and json.loads(out)["target_pauses"] == []  # 12.7 s is no pause here
    code, out, _ = cli("tracks", path, "--target-id", "T", "--json")
    assert json.loads(out)["target_pauses"] == [pytest.approx([19.9, 32.6])]
    frame.to_csv(path, index=False)  # the whole log: nothing to say
    code, out, _ = cli("tracks", path, "--target-id", "T")
    assert code == 0 and "the target:" not in out


def test_tracks_says_when_the_arena_is_too_small_to_measure_anything(tmp_path, log, cli):
    """Degrees read as metres (a GPS log) make an arena a thousandth of a metre across,
    inside every radius: every number is trivially perfect. tracks says so."""
    times, robots, target = log
    frame = frame_of(times, robots, target)
    cases = [
        (1e-5, "sensing radius (5 m)", "every robot senses the target"),
        (0.15, "communication radius (10 m)", "every pair is linked"),
    ]
    for scale, radius, what in cases:
        shrunk = frame.assign(x=frame["x"] * scale, y=frame["y"] * scale)
        path = tmp_path / "degrees.csv"
        shrunk.to_csv(path, index=False)
        code, out, err = cli("tracks", path, "--target-id", "T")
        assert code == 0, err
        assert f"within the {radius}: {what} at every step" in out, out
        assert "GPS latitude and longitude are degrees" in out
        code, out, _ = cli("tracks", path, "--target-id", "T", "--json")
        assert "are x and y in metres" in json.loads(out)["scale_note"]
    path = tmp_path / "metres.csv"
    frame.to_csv(path, index=False)
    code, out, _ = cli("tracks", path, "--target-id", "T", "--json")
    assert code == 0 and json.loads(out)["scale_note"] is None


def test_tracks_json_lists_presence(late_log, cli):
    code, out, _ = cli("tracks", late_log, "--target-id", "T", "--json", "--max-gap", "10")
    payload = json.loads(out)
    assert code == 0 and payload["max_gap"] == 10.0
    notes = {note["robot"]: note for note in payload["presence"]}
    assert set(notes) == {"r1", "r4", "r5"}  # with --max-gap 10, r2's 6 s pause is kept
    assert notes["r1"]["first_seen"] == pytest.approx(30.1) and notes["r5"]["outside"] == 2
    share = payload["metrics"]["present_fraction"]
    assert share["unit"] == "1" and 0.8 < share["value"] < 1.0


def test_tracks_writes_series_and_figure(late_log, cli, tmp_path):
    series, figure = tmp_path / "out" / "series.csv", tmp_path / "out" / "replay.png"
    code, out, err = cli(
        "tracks", late_log, "--target-id", "T", "--series", series, "--plot", figure
    )
    assert code == 0, err
    table = pd.read_csv(series)
    assert list(table.columns) == ["t", "aoi", "error", "informed_fraction", "present_fraction"]
    assert len(table) == 800 and table["t"].iloc[0] == pytest.approx(0.1)
    assert table["present_fraction"].iloc[0] == pytest.approx(5 / 6)  # r1 not yet
    assert table["present_fraction"].iloc[250] == pytest.approx(4 / 6)  # and r2 paused
    assert table["present_fraction"].iloc[-1] == pytest.approx(5 / 6)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = cli("tracks", late_log, "--target-id", "T", "--plot", tmp_path / "x.gif")
    assert code == 2 and "plot must be a .png or .pdf or .svg file" in err


def test_tracks_help_says_speeds_are_measured(cli):
    code, out, _ = cli("tracks", "--help")
    text = " ".join(out.split())
    assert code == 0
    assert "robot speed v_r [m/s] (default: the robots' mean speed measured in the data)" in text
    assert "--max-gap" in text and "default 2.0" not in text.split("--robot-speed")[1][:120]


def test_animate_a_replay(late_log, cli, tmp_path):
    out = tmp_path / "replay.gif"
    code, _, err = cli(
        "animate", "--tracks", late_log, "--target-id", "T", "--every", "100", "--out", out
    )
    assert code == 0, err
    from PIL import Image

    with Image.open(out) as image:
        assert image.n_frames == 8
    code, _, err = cli("animate", "--tracks", late_log, "--target-id", "T", "--n-robots", "3",
                       "--out", out)  # fmt: skip
    assert code == 2 and "--n-robots cannot be set for a replay" in err
    code, _, err = cli("animate", "--target-id", "T", "--out", out)
    assert code == 2 and "--target-id applies only with --tracks LOG" in err


def test_replay_frames_hide_absent_robots(late_log):
    from kinetrack.animation.replay import replay_frames

    scenario, _, tracks = analyze_tracks(late_log, "T", {})
    frames = replay_frames(scenario, tracks, 2026, 50)
    at_10s = int(np.flatnonzero(np.isclose(frames["t"], 10.0))[0])
    late, gone = tracks.robot_ids.index("r1"), tracks.robot_ids.index("r4")
    assert np.isnan(frames["pos"][at_10s, late]).all() and np.isnan(frames["age"][at_10s, late])
    assert np.isfinite(frames["pos"][at_10s, gone]).all()
    assert np.isfinite(frames["pos"][-1, late]).all() and np.isnan(frames["pos"][-1, gone]).all()


def test_a_bag_topic_that_starts_late_is_a_robot_that_comes_late(tmp_path, log):
    from kinetrack.replay.bags import write_bag

    times, robots, target = log
    late = robots.copy()
    late[times < 30.05, 1] = np.nan  # /robot1 starts late
    late[(times > 20.0) & (times < 26.0), 2] = np.nan  # /robot2 pauses
    stamps = np.round(times * 1e9).astype(np.int64) + 1_700_000_000 * 10**9
    topics = {f"/robot{i}/odom": late[:, i] for i in range(robots.shape[1])}
    topics["/target/pose"] = target
    bag = write_bag(tmp_path / "late.bag", stamps, topics, storage="ros1")
    scenario, result, tracks = analyze_tracks(
        bag, None, {}, robots=["/robot*/odom"], target="/target/pose"
    )
    notes = {note.robot: note for note in tracks.presence}
    assert set(notes) == {"/robot1/odom", "/robot2/odom"}
    assert notes["/robot1/odom"].first_seen == pytest.approx(30.1)
    assert notes["/robot2/odom"].gaps == 1
    csv = tmp_path / "same.csv"
    frame = frame_of(
        times, robots, target, {1: times >= 30.05, 2: (times <= 20.0) | (times >= 26.0)}
    )
    frame.to_csv(csv, index=False)
    _, from_csv, _ = analyze_tracks(csv, "T", {})
    for name in ("aoi", "error", "present_fraction"):
        assert result.metrics[name] == pytest.approx(from_csv.metrics[name], rel=1e-6), name


def test_replay_figure_hatches_where_the_target_is_interpolated():
    import matplotlib.pyplot as plt

    from kinetrack.plots.replay import replay_series

    t = np.arange(1, 101) * 0.1
    series = pd.DataFrame(
        {"t": t, "aoi": t, "error": 0.5, "informed_fraction": 0.5, "present_fraction": 1.0}
    )
    for pauses in ([], [(2.0, 4.5)]):
        axes = replay_series(series, 5.0, target_pauses=pauses)
        for ax in axes:
            hatched = [p for p in ax.patches if p.get_hatch()]
            assert len(hatched) == len(pauses)
            for patch, (start, end) in zip(hatched, pauses, strict=True):
                corners = patch.get_transform().transform(patch.get_path().vertices)
                xs = ax.transData.inverted().transform(corners)[:, 0]
                assert xs.min() == pytest.approx(start) and xs.max() == pytest.approx(end)
        texts = [text.get_text() for text in axes[0].texts]
        assert any("interpolated" in text for text in texts) == bool(pauses)
        plt.close(axes[0].figure)


def test_animation_links_are_every_pair_in_range_in_order():
    """The k-d tree's links are the brute-force table's: every pair (a < b) of placed
    robots within min(r_a, r_b), in (a, b) order; absent (NaN) robots have none."""
    from kinetrack.animation.simulation import _links

    team = make_scenario(groups=[
        {"name": "near", "count": 12, "comm_radius": 6.0},
        {"name": "far", "count": 8, "comm_radius": 25.0},
    ])  # fmt: skip
    radius = np.array([6.0] * 12 + [25.0] * 8)
    rng = np.random.default_rng(3)
    for draw in range(30):
        p = rng.uniform(0, 100, (20, 2))
        p[rng.random(20) < 0.2] = np.nan
        p[1] = p[0] + [6.0, 0.0]  # at exactly r_c
        gap = ((p[:, None] - p[None]) ** 2).sum(-1)
        a, b = np.nonzero(np.triu(gap <= np.minimum.outer(radius, radius) ** 2, 1))
        assert np.array_equal(_links(team, p), np.stack([p[a], p[b]], axis=1)), draw


def test_tracks_says_when_heights_differ_which_the_plane_does_not_read(tmp_path, log, cli):
    """A drone team's z is dropped: tracks says how far its heights differ, for a file's
    z column and for a bag's poses alike, and the numbers are the planar ones."""
    from kinetrack.replay.bags import write_bag

    times, robots, target = log
    frame = frame_of(times, robots, target)
    flat = tmp_path / "flat.csv"
    frame.to_csv(flat, index=False)
    raised = tmp_path / "raised.csv"
    frame.assign(z=np.where(frame["id"] == "T", 0.0, 30.0 + frame["t"] / 8)).to_csv(
        raised, index=False
    )
    code, out, err = cli("tracks", raised, "--target-id", "T")
    assert code == 0, err
    spread = 30.0 + frame["t"].max() / 8
    assert f"the positions' heights (z) span {spread:.3g} m, which the replay does not read" in out
    payloads = [
        json.loads(cli("tracks", p, "--target-id", "T", "--json")[1]) for p in (raised, flat)
    ]
    assert payloads[0]["z_spread"] == pytest.approx(spread) and payloads[1]["z_spread"] == 0.0
    assert payloads[0]["metrics"] == payloads[1]["metrics"]  # the plane's numbers
    ids = sorted(frame["id"].unique())
    grid = np.array(sorted(frame["t"].unique()))
    positions = {}
    for ident in ids:
        rows = frame[frame["id"] == ident].set_index("t").reindex(grid)
        z = np.full(len(grid), 0.0 if ident == "T" else 12.5)
        positions[f"/{ident}/pose"] = np.column_stack([rows["x"], rows["y"], z])
    stamps = (np.round(grid * 1e9)).astype(np.int64)
    bag = write_bag(tmp_path / "drones", stamps, positions, "geometry_msgs/msg/PoseStamped")
    code, out, err = cli("tracks", bag, "--robots", "/r*/pose", "--target", "/T/pose", "--json")
    assert code == 0, err
    assert json.loads(out)["z_spread"] == pytest.approx(12.5)
