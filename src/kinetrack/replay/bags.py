"""Robot logs as they are recorded: ROS 1 bags and ROS 2 bags (sqlite3 or MCAP), read with
the pure-Python ``rosbags`` library (no ROS install), into the track table ``t, id, x, y``.

Positions come from ``nav_msgs/Odometry`` (``pose.pose.position``),
``geometry_msgs/PoseStamped`` (``pose.position``), ``geometry_msgs/PoseWithCovarianceStamped``
(``pose.pose.position``) and ``tf2_msgs/TFMessage`` (each transform's translation, named by
its ``child_frame_id``). Robots and the target are chosen by shell-style patterns
(``/robot*/odom``) matched against topic names, and against TF frame names for TF topics.
Times are the message headers' stamps, or the bag's receive times when asked, in seconds
since the earliest selected sample (computed from integer nanoseconds).

Every selected position must be expressed in one frame (the headers' ``frame_id``, or a
transform's parent frame; a leading ``/`` is ignored): kinetrack does not chain
transforms, so robots' poses in frames of their own (``robot1/odom``, ``robot2/odom``) or
a target in another frame than the robots are refused, naming each frame, rather than
compared as if they shared one origin.
"""

from __future__ import annotations

from collections.abc import Sequence
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np
import pandas as pd

from kinetrack.config import ConfigError

POSE_TYPES = {
    "nav_msgs/msg/Odometry": lambda m: m.pose.pose.position,
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.position,
    "geometry_msgs/msg/PoseWithCovarianceStamped": lambda m: m.pose.pose.position,
}
TF_TYPE = "tf2_msgs/msg/TFMessage"
SUPPORTED = (*POSE_TYPES, TF_TYPE)


def is_bag(path: str | Path) -> bool:
    """A ROS 1 bag (``.bag``), a ROS 2 bag folder (with ``metadata.yaml``), or one of its
    storage files (``.db3``, ``.mcap``)."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").exists()
    return path.suffix.lower() in (".bag", ".db3", ".mcap")


def _bag_paths(path: Path) -> list[Path]:
    if path.suffix.lower() in (".db3", ".mcap"):
        return [path.parent]  # a ROS 2 storage file: the bag is its folder
    return [path]


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def read_bag(
    path: str | Path,
    robots: Sequence[str],
    target: str,
    receive_time: bool = False,
) -> tuple[pd.DataFrame, str]:
    """Read robot and target positions from a bag as a track table.

    Parameters
    ----------
    path : a ``.bag`` file, a ROS 2 bag folder, or its ``.db3``/``.mcap`` file
    robots : patterns for the robots' topics (or TF frames), e.g. ``["/robot*/odom"]``
    target : pattern for the target's topic (or TF frame)
    receive_time : use the bag's receive times instead of the header stamps

    Returns
    -------
    (frame, target_id) : columns ``t`` [s since the first sample], ``id``, ``x``, ``y``,
    ``z`` [m]; ``id`` is the topic (or TF frame) name, and ``target_id`` the target's.

    Examples
    --------
    >>> import numpy as np
    >>> from kinetrack.replay.bags import write_bag
    >>> t = np.arange(0.0, 60.0, 0.5)
    >>> positions = {"/robot1/odom": np.column_stack([10 + t, np.full_like(t, 50.0)]),
    ...              "/robot2/odom": np.column_stack([70 - 0.5 * t, np.full_like(t, 52.0)]),
    ...              "/target/odom": np.column_stack([40 + 0.2 * t, np.full_like(t, 49.0)])}
    >>> bag = write_bag("team.bag", (t * 1e9).astype(np.int64), positions, storage="ros1")
    >>> from kinetrack.replay.bags import read_bag
    >>> frame, target_id = read_bag("team.bag", ["/robot*/odom"], "/target/odom")
    >>> target_id, sorted(frame["id"].unique())
    ('/target/odom', ['/robot1/odom', '/robot2/odom', '/target/odom'])
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    name = path.name
    if not path.exists():
        raise ConfigError(f"bag {str(path)!r} does not exist")
    if not robots:
        raise ConfigError(f"{name}: give the robots' topics or frames (`robots`: a PATTERN)")
    patterns = [*robots, target]
    rows: list[tuple[int, str, float, float, float]] = []
    frames: dict[str, list[str]] = {}  # id -> the frames its positions are in, in order
    matched = {p: False for p in patterns}

    def role(ident: str) -> str | None:
        if fnmatchcase(ident, target):
            matched[target] = True
            return "target"
        for pattern in robots:
            if fnmatchcase(ident, pattern):
                matched[pattern] = True
                return "robot"
        return None

    try:
        reader = AnyReader(_bag_paths(path), default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except (AnyReaderError, OSError, ValueError) as exc:
        raise ConfigError(f"{name}: cannot read the bag ({exc})".replace("\n", " ")) from None
    try:
        wanted = []
        topics = sorted({c.topic for c in reader.connections})
        for connection in reader.connections:
            if connection.msgtype == TF_TYPE:
                wanted.append(connection)
            elif role(connection.topic) is not None:
                if connection.msgtype not in POSE_TYPES:
                    raise ConfigError(
                        f"{name}: topic {connection.topic!r} has type {connection.msgtype}; "
                        f"kinetrack reads {', '.join(SUPPORTED)}"
                    )
                wanted.append(connection)
        for connection, received, raw in reader.messages(connections=wanted):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == TF_TYPE:
                for transform in message.transforms:
                    frame = transform.child_frame_id
                    if role(frame) is None:
                        continue
                    when = received if receive_time else _stamp_ns(transform.header)
                    point = transform.transform.translation
                    rows.append((when, frame, float(point.x), float(point.y), float(point.z)))
                    _note_frame(frames, frame, transform.header.frame_id)
                continue
            when = received if receive_time else _stamp_ns(message.header)
            point = POSE_TYPES[connection.msgtype](message)
            rows.append((when, connection.topic, float(point.x), float(point.y), float(point.z)))
            _note_frame(frames, connection.topic, message.header.frame_id)
    finally:
        reader.close()
    shown = ", ".join(topics[:8]) + (" ..." if len(topics) > 8 else "")
    if not matched[target]:
        raise ConfigError(
            f"{name}: the bag has no target: `target` {target!r} matches no topic or TF "
            f"frame (topics: {shown})"
        )
    for pattern in robots:
        if not matched[pattern]:
            raise ConfigError(
                f"{name}: `robots` {pattern!r} matches no topic or TF frame (topics: {shown})"
            )
    for pattern in patterns:
        if not any(fnmatchcase(r[1], pattern) for r in rows):
            flag = "`target`" if pattern == target else "`robots`"
            raise ConfigError(
                f"{name}: {flag} {pattern!r} matches topics or frames that hold no messages; "
                "a replay needs positions of the target and of every robot pattern"
            )
    _check_one_frame(name, frames)
    times = np.array([r[0] for r in rows], dtype=np.int64)
    ids = [r[1] for r in rows]
    if not receive_time:
        _check_stamped(name, times, ids)
    frame = pd.DataFrame(
        {
            "t": (times - times.min()) / 1e9,
            "id": ids,
            "x": [r[2] for r in rows],
            "y": [r[3] for r in rows],
            "z": [r[4] for r in rows],  # not replayed: its spread is reported
        }
    )
    # Message order is kept within each id: stamps that run backwards are refused by the
    # track checks, as in a CSV file; a message repeated at one stamp is read once.
    frame = frame.sort_values("id", kind="stable").drop_duplicates(["id", "t"])
    target_ids = sorted({i for i in frame["id"] if fnmatchcase(i, target)})
    if len(target_ids) != 1:
        raise ConfigError(
            f"{name}: `target` {target!r} must match one topic or frame (got {target_ids})"
        )
    return frame.reset_index(drop=True), target_ids[0]


def _note_frame(frames: dict[str, list[str]], ident: str, frame_id: str) -> None:
    """Record that a position of ``ident`` is in ``frame_id`` (``/map`` is ``map``)."""
    seen = frames.setdefault(ident, [])
    frame = frame_id.lstrip("/")
    if not seen or seen[-1] != frame:
        seen.append(frame)


def _check_stamped(name: str, times_ns: np.ndarray, ids: list[str]) -> None:
    """Refuse an id whose messages all carry one header stamp (most often 0: headers left
    unstamped), which would collapse its log to one sample: the receive times are the
    clock to use then."""
    table = pd.DataFrame({"t": times_ns, "id": ids}).groupby("id", sort=True)["t"]
    counts, distinct, first = table.size(), table.nunique(), table.first()
    for ident in counts.index[(counts > 1) & (distinct == 1)]:
        stamp = int(first[ident])
        what = "0, unset" if stamp == 0 else f"{stamp / 1e9:.9g} s"
        raise ConfigError(
            f"{name}: all {counts[ident]} messages of {ident!r} carry one header stamp "
            f"({what}); replay with --receive-time (`receive_time`) to use the times the "
            "bag received them"
        )


def _shown_frame(frame: str) -> str:
    return repr(frame) if frame else "no frame_id"


def _check_one_frame(name: str, frames: dict[str, list[str]]) -> None:
    """Refuse positions that are not all in one frame (one line, naming the frames)."""
    for ident, seen in sorted(frames.items()):
        if len(set(seen)) > 1:
            raise ConfigError(
                f"{name}: {ident!r} changes frame during the log "
                f"({' then '.join(_shown_frame(f) for f in seen[:3])}); kinetrack does not "
                "chain transforms: its positions must stay in one frame"
            )
    members: dict[str, list[str]] = {}
    for ident, seen in sorted(frames.items()):
        members.setdefault(seen[0], []).append(ident)
    if len(members) > 1:
        listed = "; ".join(
            f"{_shown_frame(frame)}: {', '.join(ids[:3])}{' ...' if len(ids) > 3 else ''}"
            for frame, ids in sorted(members.items())
        )
        raise ConfigError(
            f"{name}: the positions are in {len(members)} different frames ({listed}); "
            "kinetrack does not chain transforms, so robots and target must be logged in "
            "one frame (such as map): record them so, or export them in one frame to a CSV "
            "of t, id, x, y"
        )


def write_bag(
    path: str | Path,
    times_ns: np.ndarray,
    positions: dict[str, np.ndarray],
    msgtype: str = "nav_msgs/msg/Odometry",
    storage: str = "sqlite3",
    stamps_ns: dict[str, np.ndarray] | None = None,
    frames: dict[str, str] | None = None,
) -> Path:
    """Write positions as a bag, one topic per id (or one ``/tf`` topic of frames): for
    tests and examples. ``times_ns`` (steps,) integer nanoseconds; ``positions`` maps a
    topic (or frame) to its (steps, 2) positions [m] (or (steps, 3), with heights z);
    ``storage`` is ``ros1``, ``sqlite3`` or ``mcap``; a NaN position is a time at which
    that topic sent nothing (a robot that comes late or pauses). ``stamps_ns`` gives a
    topic header stamps other than its receive times (a clock that runs backwards, in
    tests). ``frames`` gives a topic (or TF frame) a header ``frame_id`` (a transform's
    parent frame) other than ``map``.

    Examples
    --------
    A ROS 2 bag (a folder) of one robot's poses, two samples a second apart:

    >>> import numpy as np
    >>> from kinetrack.replay.bags import write_bag
    >>> stamps = np.array([0, 10**9], dtype=np.int64)
    >>> bag = write_bag("walk", stamps, {"/scout/pose": np.array([[1.0, 2.0], [1.5, 2.0]])},
    ...                 msgtype="geometry_msgs/msg/PoseStamped")
    >>> sorted(p.suffix for p in bag.iterdir())
    ['.db3', '.yaml']
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    ros1 = storage == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = store.types

    def header(t: int, frame: str):
        stamp = types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        fields = {"stamp": stamp, "frame_id": frame}
        if ros1:
            fields["seq"] = 0
        return types["std_msgs/msg/Header"](**fields)

    def pose(x: float, y: float, z: float):
        point = types["geometry_msgs/msg/Point"](x=x, y=y, z=z)
        turn = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        return types["geometry_msgs/msg/Pose"](position=point, orientation=turn)

    frame_of = {ident: "map" for ident in positions} | dict(frames or {})

    def height(xy: np.ndarray, k: int) -> float:
        return float(xy[k, 2]) if xy.shape[1] > 2 else 0.0

    def message(t: int, ident: str, x: float, y: float, z: float):
        if msgtype == "nav_msgs/msg/Odometry":
            zero = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            twist = types["geometry_msgs/msg/Twist"](linear=zero, angular=zero)
            return types[msgtype](
                header=header(t, frame_of[ident]),
                child_frame_id=ident,
                pose=types["geometry_msgs/msg/PoseWithCovariance"](
                    pose=pose(x, y, z), covariance=np.zeros(36)
                ),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](
                    twist=twist, covariance=np.zeros(36)
                ),
            )
        if msgtype == "geometry_msgs/msg/PoseStamped":
            return types[msgtype](header=header(t, frame_of[ident]), pose=pose(x, y, z))
        if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
            return types[msgtype](
                header=header(t, frame_of[ident]),
                pose=types["geometry_msgs/msg/PoseWithCovariance"](
                    pose=pose(x, y, z), covariance=np.zeros(36)
                ),
            )
        raise ConfigError(f"msgtype must be one of {', '.join(SUPPORTED)} (got {msgtype!r})")

    def serialize(value, typename: str):
        return (
            store.serialize_ros1(value, typename) if ros1 else store.serialize_cdr(value, typename)
        )

    if ros1:
        writer = Writer1(path)
    else:
        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        if msgtype == TF_TYPE:
            connection = writer.add_connection("/tf", TF_TYPE, typestore=store)
            for k, t in enumerate(int(v) for v in times_ns):
                transforms = []
                for ident, xy in positions.items():
                    if np.isnan(xy[k]).any():
                        continue
                    move = types["geometry_msgs/msg/Vector3"](
                        x=float(xy[k, 0]), y=float(xy[k, 1]), z=height(xy, k)
                    )
                    turn = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
                    transforms.append(
                        types["geometry_msgs/msg/TransformStamped"](
                            header=header(t, frame_of[ident]),
                            child_frame_id=ident,
                            transform=types["geometry_msgs/msg/Transform"](
                                translation=move, rotation=turn
                            ),
                        )
                    )
                value = types[TF_TYPE](transforms=transforms)
                writer.write(connection, t, serialize(value, TF_TYPE))
            return path
        connections = {
            ident: writer.add_connection(ident, msgtype, typestore=store) for ident in positions
        }
        stamps = stamps_ns or {}
        for k, t in enumerate(int(v) for v in times_ns):
            for ident, xy in positions.items():
                if np.isnan(xy[k]).any():  # not logged at this time
                    continue
                stamp = int(stamps[ident][k]) if ident in stamps else t
                value = message(stamp, ident, float(xy[k, 0]), float(xy[k, 1]), height(xy, k))
                writer.write(connections[ident], t, serialize(value, msgtype))
    return path
