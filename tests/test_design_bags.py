"""ROS bags (ROS 1, ROS 2 sqlite3 and MCAP) replay exactly as the same positions in CSV."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kinetrack import make_scenario
from kinetrack.config import ConfigError
from kinetrack.engine.simulate import Run
from kinetrack.replay.bags import read_bag, write_bag
from kinetrack.replay.tracks import analyze_tracks

STEPS = 200
START_NS = 1_700_000_000 * 10**9  # an epoch-like start: times are taken relative to it


@pytest.fixture(scope="module")
def logged(seed):
    """Engine trajectories of 6 robots and a target, 20 s at 0.1 s."""
    sc = make_scenario(n_robots=6, duration=STEPS * 0.1)
    run = Run(sc, seed, 0, 0, series=False)
    positions = [run.state.pos.copy()]
    while run.step < sc.n_steps:
        run.advance(1)
        positions.append(run.state.pos.copy())
    robots = np.array(positions)
    times_ns = START_NS + np.arange(STEPS + 1, dtype=np.int64) * 100_000_000
    tracks = {f"/robot{i}/odom": robots[:, i] for i in range(6)}
    tracks["/target/pose"] = run.target_pos
    return times_ns, tracks


def _csv(tmp_path, times_ns, tracks, names=None) -> tuple:
    names = names or {k: k for k in tracks}
    t = (times_ns - times_ns.min()) / 1e9
    frame = pd.concat(
        [
            pd.DataFrame({"t": t, "id": names[k], "x": xy[:, 0], "y": xy[:, 1]})
            for k, xy in tracks.items()
        ]
    )
    path = tmp_path / "same.csv"
    frame.to_csv(path, index=False)
    return path


SETTINGS = {"target_speed": 2.0, "robot_speed": 2.0}


@pytest.mark.parametrize(
    ("storage", "msgtype", "name"),
    [
        ("ros1", "nav_msgs/msg/Odometry", "log.bag"),
        ("sqlite3", "nav_msgs/msg/Odometry", "log2"),
        ("mcap", "geometry_msgs/msg/PoseStamped", "log3"),
        ("sqlite3", "geometry_msgs/msg/PoseWithCovarianceStamped", "log4"),
    ],
)
def test_bag_replay_equals_csv_replay(tmp_path, logged, storage, msgtype, name):
    times_ns, tracks = logged
    robot_tracks = {k: v for k, v in tracks.items() if k != "/target/pose"}
    bag = write_bag(
        tmp_path / name,
        times_ns,
        {**robot_tracks, "/target/pose": tracks["/target/pose"]},
        msgtype,
        storage,
    )
    got = analyze_tracks(
        bag, None, SETTINGS, 0.1, 100.0, robots=["/robot*/odom"], target="/target/pose"
    )
    want = analyze_tracks(_csv(tmp_path, times_ns, tracks), "/target/pose", SETTINGS, 0.1, 100.0)
    assert got[0] == want[0]
    assert got[1].metrics == pytest.approx(want[1].metrics, rel=0, abs=0, nan_ok=True)
    np.testing.assert_array_equal(got[2].replay.robot_pos, want[2].replay.robot_pos)


def test_tf_frames_replay_equal_csv(tmp_path, logged):
    times_ns, tracks = logged
    frames = {k.split("/")[1]: v for k, v in tracks.items()}  # robot0 ... target
    bag = write_bag(tmp_path / "tf", times_ns, frames, "tf2_msgs/msg/TFMessage", "mcap")
    got = analyze_tracks(bag, None, SETTINGS, 0.1, 100.0, robots=["robot*"], target="target")
    want = analyze_tracks(_csv(tmp_path, times_ns, frames), "target", SETTINGS, 0.1, 100.0)
    assert got[1].metrics == pytest.approx(want[1].metrics, rel=0, abs=0, nan_ok=True)


def test_receive_time_is_used_when_asked(tmp_path, logged):
    times_ns, tracks = logged
    bag = write_bag(tmp_path / "b", times_ns, tracks, storage="sqlite3")
    stamped, _ = read_bag(bag, ["/robot*/odom"], "/target/pose")
    received, _ = read_bag(bag, ["/robot*/odom"], "/target/pose", receive_time=True)
    pd.testing.assert_frame_equal(stamped, received)  # written with equal times
    assert stamped["t"].min() == 0.0 and stamped["t"].max() == pytest.approx(20.0)


def test_bag_errors_are_one_line(tmp_path, logged, cli):
    times_ns, tracks = logged
    bag = write_bag(tmp_path / "b", times_ns, tracks, storage="mcap")
    cases = [
        (
            ["--robots", "/drone*/odom", "--target", "/target/pose"],
            "--robots '/drone*/odom' matches no topic",
        ),
        (["--robots", "/robot*/odom", "--target", "/missing"], "the bag has no target"),
        (["--robots", "/robot*/odom"], "a bag needs --target"),
    ]
    for args, needle in cases:
        code, _, err = cli("tracks", bag, *args)
        assert code == 2 and needle in err and err.count("\n") == 1, err
    other = tmp_path / "strings"
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with Writer(other, version=9) as writer:
        connection = writer.add_connection("/robot1/odom", "std_msgs/msg/String", typestore=store)
        text = store.types["std_msgs/msg/String"](data="hello")
        writer.write(connection, 1, store.serialize_cdr(text, "std_msgs/msg/String"))
    code, _, err = cli("tracks", other, "--robots", "/robot*/odom", "--target", "/t")
    assert code == 2 and "has type std_msgs/msg/String" in err
    code, _, err = cli("tracks", tmp_path / "nothing.bag", "--robots", "x", "--target", "y")
    assert code == 2 and "does not exist" in err


def test_tracks_cli_reads_a_bag(tmp_path, logged, cli):
    import json

    times_ns, tracks = logged
    bag = write_bag(tmp_path / "log.bag", times_ns, tracks, storage="ros1")
    code, out, err = cli(
        "tracks",
        bag,
        "--robots",
        "/robot*/odom",
        "--target",
        "/target/pose",
        "--json",
        "--arena-side",
        "100",
    )
    assert code == 0, err
    payload = json.loads(out)
    assert payload["n_robots"] == 6 and payload["metrics"]["aoi"]["unit"] == "s"


def test_positions_in_different_frames_are_refused_not_mixed(tmp_path, logged, cli):
    """Each robot's odometry in a frame of its own, or a target in another frame than the
    robots, has no common origin: refused with one line naming the frames."""
    times_ns, tracks = logged
    own = {k: k.strip("/").replace("/odom", "/odom_frame") for k in tracks if "robot" in k}
    cases = [
        (own, "Odometry", "sqlite3", "7 different frames"),
        ({"/target/pose": "world"}, "PoseStamped", "mcap", "2 different frames ('map': "),
    ]
    for frames, kind, storage, needle in cases:
        msgtype = {"Odometry": "nav_msgs/msg/Odometry"}.get(kind, f"geometry_msgs/msg/{kind}")
        bag = write_bag(tmp_path / f"b{len(frames)}", times_ns, tracks, msgtype, storage,
                        frames=frames)  # fmt: skip
        with pytest.raises(ConfigError, match="does not chain transforms") as info:
            read_bag(bag, ["/robot*/odom"], "/target/pose")
        assert needle in str(info.value), info.value
        code, _, err = cli("tracks", bag, "--robots", "/robot*/odom", "--target", "/target/pose")
        assert code == 2 and needle in err and err.count("\n") == 1, err
    tf = {k.split("/")[1]: v for k, v in tracks.items()}
    bag = write_bag(tmp_path / "tf", times_ns, tf, "tf2_msgs/msg/TFMessage", "mcap",
                    frames={"robot0": "robot0/odom"})  # fmt: skip
    with pytest.raises(
        ConfigError, match="'map': robot1, robot2, robot3 ...; 'robot0/odom': robot0"
    ):
        read_bag(bag, ["robot*"], "target")


def test_a_leading_slash_names_the_same_frame(tmp_path, logged):
    """ROS 1's '/map' is tf2's 'map': one frame, and the replay is the CSV's."""
    times_ns, tracks = logged
    bag = write_bag(tmp_path / "slash.bag", times_ns, tracks, storage="ros1",
                    frames={"/target/pose": "/map"})  # fmt: skip
    got = analyze_tracks(
        bag, None, SETTINGS, 0.1, 100.0, robots=["/robot*/odom"], target="/target/pose"
    )
    want = analyze_tracks(_csv(tmp_path, times_ns, tracks), "/target/pose", SETTINGS, 0.1, 100.0)
    assert got[1].metrics == pytest.approx(want[1].metrics, rel=0, abs=0, nan_ok=True)


def test_a_topic_that_changes_frame_is_refused(tmp_path):
    """A topic whose poses switch from 'map' to 'odom' mid-log is refused, not spliced."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types, kind = store.types, "geometry_msgs/msg/PoseStamped"

    def pose(t, frame, x):
        stamp = types["builtin_interfaces/msg/Time"](sec=t, nanosec=0)
        point = types["geometry_msgs/msg/Point"](x=x, y=1.0, z=0.0)
        turn = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        return types[kind](
            header=types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame),
            pose=types["geometry_msgs/msg/Pose"](position=point, orientation=turn),
        )

    bag = tmp_path / "switch"
    with Writer(bag, version=9) as writer:
        robot = writer.add_connection("/robot1/pose", kind, typestore=store)
        target = writer.add_connection("/target/pose", kind, typestore=store)
        for t in range(4):
            frame = "map" if t < 2 else "odom"
            writer.write(robot, t * 10**9, store.serialize_cdr(pose(t, frame, 2.0 * t), kind))
            writer.write(target, t * 10**9, store.serialize_cdr(pose(t, "map", 5.0), kind))
    with pytest.raises(ConfigError, match=r"'/robot1/pose' changes frame during the log "
                       r"\('map' then 'odom'\)"):  # fmt: skip
        read_bag(bag, ["/robot*/pose"], "/target/pose")


@pytest.mark.parametrize("stamp", [0, 1_700_000_000 * 10**9])
def test_unstamped_headers_are_refused_with_the_receive_times_named(tmp_path, logged, stamp):
    """Headers left at one stamp (0, unset) collapsed each topic to one sample; the bag's
    receive times replay it."""
    times_ns, tracks = logged
    stamps = {k: np.full_like(times_ns, stamp) for k in tracks if k != "/target/pose"}
    bag = write_bag(tmp_path / "b", times_ns, tracks, storage="mcap", stamps_ns=stamps)
    needle = r"all 201 messages of '/robot0/odom' carry one header stamp \((0, unset|1\.7e\+09 s)\)"
    with pytest.raises(ConfigError, match=needle + "; replay with --receive-time"):
        read_bag(bag, ["/robot*/odom"], "/target/pose")
    received, _ = read_bag(bag, ["/robot*/odom"], "/target/pose", receive_time=True)
    assert received.groupby("id").size().tolist() == [201] * 7
