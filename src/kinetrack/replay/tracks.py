"""Replay of logged tracks: who is present when, the grid, the replay's scenario and its
run (docs/model.md section 12). Reading and writing track files is in
:mod:`kinetrack.replay.files`, a replay's series and figure in
:mod:`kinetrack.replay.outputs`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from kinetrack.config import (
    LENGTH_LIMIT,
    REPLAY_MAX_GAP,
    ConfigError,
    Scenario,
    make_scenario,
)
from kinetrack.engine.replay import PresenceReplay, replay_present
from kinetrack.engine.simulate import Replay, RunResult, replay_run
from kinetrack.memory import require_memory
from kinetrack.replay.files import (  # noqa: F401  (the track format's API, here too)
    check_tracks,
    read_tracks,
    samples_by_id,
    write_tracks,
)

DERIVED_FIELDS = ("n_robots", "duration", "robot_motion", "target_motion", "turn_noise", "dt")


MAX_GAP = REPLAY_MAX_GAP


@dataclass(frozen=True)
class Presence:
    """How much of the replay one robot was logged for.

    ``share`` of the grid's steps present; ``first_seen``/``last_seen`` [s of the replay]
    (NaN if never present); ``gaps`` the pauses longer than ``max_gap`` that fall on the
    grid; ``outside`` the samples lying outside the target's span (not replayed).
    """

    robot: str
    share: float
    first_seen: float
    last_seen: float
    gaps: int
    outside: int

    def describe(self, duration: float) -> str:
        """One line for a person, e.g. ``robot4: present 33% of the replay, first seen at
        600.0 s``."""
        if not self.share > 0:
            return (
                f"{self.robot}: never present at a step of the replay ({self.outside} of its "
                "samples lie outside the target's span)"
            )
        parts = [f"{self.robot}: present {100 * self.share:.0f}% of the replay"]
        if self.first_seen > 0:
            parts.append(f"first seen at {self.first_seen:.1f} s")
        if self.last_seen < duration:
            parts.append(f"last seen at {self.last_seen:.1f} s")
        if self.gaps:
            parts.append(f"absent in {self.gaps} gap(s) between samples")
        if self.outside:
            parts.append(f"{self.outside} samples outside the target's span, not replayed")
        return ", ".join(parts)


@dataclass(frozen=True)
class Tracks:
    """Resampled logs: robot ids, grid times and the replay arrays.

    ``times`` (steps + 1,) the grid in the file's clock [s]; ``replay`` a
    :class:`~kinetrack.engine.run.Replay` when every robot is present at every step,
    else a :class:`~kinetrack.engine.replay.PresenceReplay`; ``presence`` one
    :class:`Presence` per robot not present throughout or with samples outside the
    target's span; ``max_gap`` [s] the longest pause that still counts as present;
    ``target_pauses`` the target's own pauses longer than ``max_gap``, each its
    ``(from, to)`` [s] on the replay's clock: the target is interpolated across them;
    ``z_spread`` [m] how far the log's heights differ (not replayed: the arena is a plane).
    """

    robot_ids: list[str]
    times: np.ndarray
    replay: Replay | PresenceReplay
    arena_side: float
    origin: tuple[float, float]
    robot_speed: float
    target_speed: float
    presence: tuple[Presence, ...] = ()
    max_gap: float = MAX_GAP
    name: str = ""
    target_pauses: tuple[tuple[float, float], ...] = ()
    z_spread: float = 0.0

    def height_note(self) -> str | None:
        """One line for a person when the log's positions have heights that differ (a
        ``z`` column, or the z of a bag's poses), which the planar replay does not read:
        its distances, links and fixes are horizontal (None when they do not differ)."""
        if not self.z_spread > 0:
            return None
        return (
            f"note: the positions' heights (z) span {self.z_spread:.3g} m, which the replay "
            "does not read: its arena is a plane, so distances, links and fixes are "
            "horizontal, and robots at different heights count as close when they are "
            "above one another"
        )

    def target_note(self) -> str | None:
        """One line for a person when the target's own log pauses for longer than
        ``max_gap`` (None when it does not): its position there is the straight line
        between the samples around the pause, and robots sense and are measured against
        that line."""
        if not self.target_pauses:
            return None
        start, end = max(self.target_pauses, key=lambda pause: pause[1] - pause[0])
        return (
            f"the target: {len(self.target_pauses)} pause(s) longer than --max-gap "
            f"({self.max_gap:g} s) in its log, the longest {end - start:.1f} s (from "
            f"{start:.1f} to {end:.1f} s); its position there is a straight line between "
            "its samples"
        )

    @property
    def everyone_present(self) -> bool:
        """Whether every robot is present at every step (the replay is then exact
        today's: one team throughout)."""
        return isinstance(self.replay, Replay)


def scale_note(scenario: Scenario) -> str | None:
    """One line for a person when the arena is so small against the radii that nothing
    is left to measure (None otherwise): its diagonal within the smallest sensing radius
    (every robot senses the target at every step) or communication radius (every pair is
    linked at every step). Most often the positions are not in metres (GPS latitude and
    longitude are degrees), or the radii are the defaults, not the team's."""
    diagonal = scenario.arena_side * math.sqrt(2.0)
    groups = scenario.team_groups
    reaches = [
        ("sensing radius", "--sense-radius", "every robot senses the target",
         min(g.sense_radius for g in groups)),
        ("communication radius", "--comm-radius", "every pair is linked",
         min(g.comm_radius for g in groups)),
    ]  # fmt: skip
    within = [reach for reach in reaches if diagonal <= reach[3]]
    if not within:
        return None
    what, flag, consequence, radius = within[0]
    return (
        f"note: the arena's diagonal is {diagonal:.3g} m, within the {what} ({radius:g} m): "
        f"{consequence} at every step, so the replay measures nothing of the team; are x "
        "and y in metres "
        f"(GPS latitude and longitude are degrees: project them first), and is {flag} your "
        "team's?"
    )


def _present_steps(
    times: np.ndarray, start: float, dt: float, steps: int, max_gap: float
) -> list[tuple[int, int]]:
    """The grid steps ``(first, last)`` (inclusive) at which a robot sampled at
    ``times`` is present: between its first and last samples, less the inside of every
    pause longer than ``max_gap`` [s]."""
    breaks = np.flatnonzero(np.diff(times) > max_gap)
    lows = np.concatenate([[0], breaks + 1])
    highs = np.concatenate([breaks, [times.size - 1]])
    spans = []
    for low, high in zip(lows, highs, strict=True):
        first = max(0, int(np.ceil((times[low] - start) / dt - 1e-9)))
        last = min(steps, int(np.floor((times[high] - start) / dt + 1e-9)))
        if first > last:
            continue
        if spans and first <= spans[-1][1] + 1:  # a pause with no grid time inside it
            spans[-1] = (spans[-1][0], max(last, spans[-1][1]))
        else:
            spans.append((first, last))
    return spans


def resample(
    frame: pd.DataFrame,
    target_id: str,
    dt: float,
    arena_side: float | None = None,
    name: str = "tracks",
    origin: tuple[float, float] = (0.0, 0.0),
    max_gap: float = MAX_GAP,
    arena_source: str = "",
) -> Tracks:
    """Put every track on the grid of step ``dt`` over the target's span and build the
    replay (docs/model.md section 12).

    Without ``arena_side`` the arena is the samples' bounding box; with it, positions
    less ``origin`` [m] (a map's lower-left corner in the world frame) must lie in
    ``[0, arena_side]`` (``arena_source`` names where that arena came from, e.g. a map, for
    the refusal). A robot is present at a grid time between its first and last
    samples, except inside a pause longer than ``max_gap`` [s]."""
    target_id = str(target_id)
    groups = samples_by_id(frame)
    ids = list(groups)
    if target_id not in ids:
        shown = ", ".join(map(repr, ids[:8])) + (" ..." if len(ids) > 8 else "")
        raise ConfigError(f"{name}: target id {target_id!r} is not in the file (ids: {shown})")
    robots = [i for i in ids if i != target_id]
    if len(robots) < 2:
        raise ConfigError(f"{name}: needs at least 2 robots besides the target (got {len(robots)})")
    start, end = float(groups[target_id][0][0]), float(groups[target_id][0][-1])
    span_steps = (end - start) / dt  # a float: a tiny dt makes more steps than any int
    if not span_steps < 2**53:
        raise ConfigError(
            f"{name}: dt={dt:g} s cuts the target's {end - start:g} s log into "
            f"{span_steps:.3g} steps, more than 2**53; use a larger `dt`"
        )
    steps = int(np.floor(span_steps + 1e-9))
    if steps < 1:
        raise ConfigError(
            f"{name}: the target's log spans less than one step of dt={dt:g} s "
            f"(its span {max(0.0, end - start):g} s)"
        )
    spans = {i: _present_steps(groups[i][0], start, dt, steps, max_gap) for i in robots}
    everyone = all(spans[i] == [(0, steps)] for i in robots)
    present_steps = sum(last - first + 1 for i in robots for first, last in spans[i])
    require_memory(
        f"{name}: {len(robots) + 1} tracks on {steps + 1} samples of dt={dt:g} s",
        (steps + 1) * 16 * 4 + present_steps * 16 * 4,  # positions on the grid, clipped copies
        "use a larger `dt` or a shorter log",
    )
    times = start + np.arange(steps + 1) * dt
    if arena_side is None:
        origin = (float(frame["x"].min()), float(frame["y"].min()))
        arena_side = float(max(frame["x"].max() - origin[0], frame["y"].max() - origin[1]))
        if arena_side <= 0:
            raise ConfigError(f"{name}: all positions coincide; the arena has no extent")
        if arena_side > LENGTH_LIMIT:  # else refused as if the user had given --arena-side
            raise ConfigError(
                f"{name}: the samples' bounding box is {arena_side:g} m across, more than "
                f"the largest arena ({LENGTH_LIMIT:g} m); are all positions in metres, "
                "in one frame?"
            )
    else:
        low = min(frame["x"].min() - origin[0], frame["y"].min() - origin[1])
        high = max(frame["x"].max() - origin[0], frame["y"].max() - origin[1])
        if low < 0 or high > arena_side:
            where = "" if origin == (0.0, 0.0) else f" (after the map's origin {origin})"
            hint = (
                "are the positions in that map's frame?" if arena_source
                else "omit `arena_side` to use the bounding box"
            )  # fmt: skip
            raise ConfigError(
                f"{name}: positions span [{low:g}, {high:g}] m{where}, outside the arena "
                f"[0, {arena_side:g}] m{' of ' + arena_source if arena_source else ''}; {hint}"
            )
    shift = np.array(origin)

    def on_grid(ident: str, first: int = 0, last: int = steps) -> np.ndarray:
        t, x, y = groups[ident]
        at = times[first : last + 1]
        path = np.column_stack([np.interp(at, t, x), np.interp(at, t, y)])
        return np.clip(path - shift, 0.0, arena_side)

    target_pos = on_grid(target_id)
    target_vel = np.zeros_like(target_pos)
    target_vel[1:] = np.diff(target_pos, axis=0) / dt
    target_vel[0] = target_vel[1]
    target_speed = float(np.linalg.norm(target_vel[1:], axis=1).mean())
    if everyone:
        robot_pos = np.stack([on_grid(i) for i in robots], axis=1)  # (steps + 1, N, 2)
        robot_speed = float(np.linalg.norm(np.diff(robot_pos, axis=0), axis=2).mean() / dt)
        replay: Replay | PresenceReplay = Replay(robot_pos, target_pos, target_vel)
    else:
        intervals = [
            (r, first, last, on_grid(ident, first, last))
            for r, ident in enumerate(robots)
            for first, last in spans[ident]
        ]
        moves = [np.linalg.norm(np.diff(path, axis=0), axis=1) for *_, path in intervals]
        moved = np.concatenate(moves) if moves else np.zeros(0)
        robot_speed = float(moved.mean() / dt) if moved.size else 0.0
        replay = PresenceReplay.from_intervals(target_pos, target_vel, len(robots), intervals)
    notes = []
    for ident in robots:
        stamps = groups[ident][0]
        outside = int(((stamps < start - 1e-9 * dt) | (stamps > end + 1e-9 * dt)).sum())
        present = spans[ident]
        if present == [(0, steps)] and not outside:
            continue
        count = sum(last - first + 1 for first, last in present)
        notes.append(
            Presence(
                ident,
                count / (steps + 1),
                present[0][0] * dt if present else math.nan,
                present[-1][1] * dt if present else math.nan,
                max(0, len(present) - 1),
                outside,
            )
        )
    stamps = groups[target_id][0]
    pauses = np.flatnonzero(np.diff(stamps) > max_gap)
    return Tracks(
        robots,
        times,
        replay,
        arena_side,
        origin,
        robot_speed,
        target_speed,
        tuple(notes),
        max_gap,
        name,
        tuple((float(stamps[k] - start), float(stamps[k + 1] - start)) for k in pauses),
    )


def tracks_scenario(tracks: Tracks, settings: dict[str, Any], dt: float) -> Scenario:
    """The scenario of a replay: data-derived fields plus the user's settings."""
    given = [k for k in settings if k in DERIVED_FIELDS]  # map fields come from --map
    if given:
        raise ConfigError(f"{', '.join(given)} cannot be set for tracks: taken from the data")
    tiny = 1e-9  # a fleet that never moves still needs a positive nominal speed
    derived = {
        "robot_speed": max(tracks.robot_speed, tiny),
        "target_speed": max(tracks.target_speed, tiny),
    }
    return make_scenario(
        {
            **derived,
            **settings,
            "dt": dt,
            "n_robots": len(tracks.robot_ids),
            "arena_side": tracks.arena_side,
            "duration": round((len(tracks.times) - 1) * dt, 9),
        }
    )


def analyze_tracks(
    path: str | Path,
    target_id: str | None,
    settings: dict[str, Any] | None = None,
    dt: float = 0.1,
    arena_side: float | None = None,
    seed: int = 2026,
    *,
    series: bool = False,
    **reading: Any,
) -> tuple[Scenario, RunResult, Tracks]:
    """Read, resample and replay a track file or a ROS bag; return scenario, metrics and
    the tracks. ``reading`` holds :func:`load_tracks`' keywords (``robots``, ``target``,
    ``receive_time``, ``map_file``, ``map_resolution``, ``max_gap``).

    A CSV or Parquet file names the target by ``target_id``; a bag (see
    :mod:`kinetrack.replay.bags`) chooses robots and target by the ``robots`` and
    ``target`` patterns, with header stamps or, with ``receive_time``, receive times.
    With ``map_file`` (a ROS ``map_server`` YAML, or a PNG/PGM/NPY with
    ``map_resolution``) the arena is the map, positions are taken in its frame (less its
    ROS origin), and links and fixes need a clear line of sight through it. A robot
    takes part only while it is logged (pauses longer than ``max_gap`` [s] are absences;
    docs/model.md section 12). With ``series``, the result's ``series`` is (steps, 4):
    team AoI [s], error [d_max], informed and present shares after each step.

    Examples
    --------
    >>> import numpy as np
    >>> from kinetrack.replay.tracks import write_tracks
    >>> t = np.arange(0.0, 60.0, 0.5)  # two robots crossing, a slow target between them
    >>> robots = np.stack([np.column_stack([10 + t, np.full_like(t, 50.0)]),
    ...                    np.column_stack([70 - 0.5 * t, np.full_like(t, 52.0)])], axis=1)
    >>> target = np.column_stack([40 + 0.2 * t, np.full_like(t, 49.0)])
    >>> write_tracks("log.csv", t, robots, target)
    >>> from kinetrack.replay.tracks import analyze_tracks
    >>> scenario, result, tracks = analyze_tracks("log.csv", target_id="target")
    >>> scenario.n_robots, scenario.arena_side, round(scenario.target_speed, 2)
    (2, 60.0, 0.2)
    >>> bool(0.0 <= result.metrics["error"] <= 1.0)
    True
    """
    scenario, tracks = load_tracks(path, target_id, settings, dt, arena_side, **reading)
    return scenario, replay_tracks(scenario, tracks, seed, series), tracks


def load_tracks(
    path: str | Path,
    target_id: str | None,
    settings: dict[str, Any] | None = None,
    dt: float = 0.1,
    arena_side: float | None = None,
    *,
    robots: Sequence[str] = (),
    target: str | None = None,
    receive_time: bool = False,
    map_file: str | Path | None = None,
    map_resolution: float | None = None,
    max_gap: float = MAX_GAP,
) -> tuple[Scenario, Tracks]:
    """Read and resample a log (:func:`analyze_tracks` less the replay): the replay's
    scenario and the tracks."""
    from kinetrack.replay.bags import is_bag, read_bag

    if not dt > 0:
        raise ConfigError(f"dt must be > 0 (got {dt})")
    if arena_side is not None and not arena_side > 0:
        raise ConfigError(f"arena_side must be > 0 (got {arena_side})")
    if not (isinstance(max_gap, (int, float)) and max_gap > 0 and math.isfinite(max_gap)):
        raise ConfigError(f"max_gap must be > 0 and finite (got {max_gap})")
    name = Path(path).name
    if is_bag(path):
        if target is None:
            raise ConfigError(f"{name}: a bag needs `target` (a PATTERN: the target's topic)")
        frame, target_id = read_bag(path, robots, target, receive_time)
        frame = check_tracks(frame, name)
    else:
        if target_id is None:
            raise ConfigError(f"{name}: a track file needs `target_id` (the target's id)")
        frame = read_tracks(path)
    settings = dict(settings or {})
    origin = (0.0, 0.0)
    if map_file is not None:
        from kinetrack.maps.scenario import file_map

        grid = file_map(str(map_file), map_resolution)
        width, height = grid.extent
        if arena_side is not None and abs(arena_side - width) > 1e-9 * width:
            raise ConfigError(
                f"arena_side must equal the map's extent {width:g} m with `map_file` "
                f"(got {arena_side})"
            )
        arena_side, origin = max(width, height), grid.origin
        settings.update(map_file=str(map_file), line_of_sight=True)
        if map_resolution is not None:
            settings["map_resolution"] = map_resolution
    source = f"the map {Path(map_file).name}" if map_file is not None else ""
    tracks = resample(frame, target_id, dt, arena_side, name, origin, max_gap, source)
    tracks = replace(tracks, z_spread=frame.attrs.get("z_spread", 0.0))
    return tracks_scenario(tracks, settings, dt), tracks


def replay_tracks(scenario: Scenario, tracks: Tracks, seed: int, series: bool = False) -> RunResult:
    """Replay resampled tracks: metrics (with ``present_fraction``) and, with ``series``,
    the (steps, 4) per-step team AoI, error, informed and present shares."""
    if tracks.everyone_present:  # one team throughout: exactly the engine's replay
        result = replay_run(scenario, tracks.replay, seed, series)
        trace = None
        if series:
            trace = np.column_stack([result.series, np.ones(scenario.n_steps)])
        return RunResult({**result.metrics, "present_fraction": 1.0}, trace)
    counts = tracks.replay.present_counts()
    if not counts[scenario.n_steps - scenario.window_steps + 1 :].any():
        window = scenario.window_steps * scenario.dt
        raise ConfigError(
            f"no robot is present in the metric window (the last {window:g} s of the "
            "replay); set `steady_fraction` larger or replay a span the robots were logged"
        )
    metrics, trace, _ = replay_present(scenario, tracks.replay, seed, series)
    return RunResult(metrics, trace)
