"""Animation of a replay of logged tracks (``animate --tracks``), and the verb of
``kinetrack animate``: a simulation or a replay."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from kinetrack.animation.simulation import ANIMATION_SUFFIXES, _links, animate
from kinetrack.config import REPLAY_MAX_GAP, ConfigError, Scenario
from kinetrack.outputs import check_output_file


def replay_frames(scenario: Scenario, tracks, seed: int, every: int) -> dict[str, np.ndarray]:
    """:func:`record_frames` of a replay of logged tracks
    (:class:`~kinetrack.replay.tracks.Tracks`): absent robots have NaN positions and
    ages (they are not drawn); the team AoI and error are over the robots present."""
    from kinetrack.engine.replay import PresenceReplay, replay_present

    replay = tracks.replay
    if not isinstance(replay, PresenceReplay):  # everyone present: one interval each
        steps = replay.robot_pos.shape[0] - 1
        replay = PresenceReplay.from_intervals(
            replay.target_pos, replay.target_vel, replay.robot_pos.shape[1],
            [(r, 0, steps, replay.robot_pos[:, r]) for r in range(replay.robot_pos.shape[1])],
        )  # fmt: skip
    _, series, shots = replay_present(scenario, replay, seed, series=True, frames_every=every)
    steps = shots.step
    ages = np.where(shots.stamp >= -1, steps[:, None] - np.maximum(shots.stamp, 0), np.nan)
    return {
        "pos": shots.pos,
        "age": ages * scenario.dt,
        "target": replay.target_pos[steps],
        "t": steps * scenario.dt,
        "aoi": series[steps - 1, 0],
        "error": series[steps - 1, 1],
        "links": [_links(scenario, p) for p in shots.pos],
    }


REPLAY_GRID_FIELDS = ("dt", "arena_side", "map_resolution")
"""Scenario flags that ``animate --tracks`` reads as the replay's grid."""


def animate_log(
    out: str | Path,
    *,
    seed: int = 2026,
    every: int | None = None,
    fps: int = 20,
    tracks_path: str | Path | None = None,
    target_id: str | None = None,
    settings: dict[str, Any] | None = None,
    config: str | Path | None = None,
    log_map: str | Path | None = None,
    max_gap: float = REPLAY_MAX_GAP,
    **reading: Any,
) -> Path:
    """Animate a simulation of ``settings`` (and ``config``), or, with ``tracks_path``,
    the replay of that log as :func:`~kinetrack.replay.tracks.analyze_tracks` reads it
    (``settings`` then holds the replay's fields and its ``dt``, ``arena_side`` and
    ``map_resolution``; ``reading`` the bag options; ``log_map`` the map the log's
    positions are on, its ``map_file``). A simulation's own map is ``settings``'
    ``map_file``."""
    from kinetrack.config import TRACK_SETTINGS, load_scenario, make_scenario
    from kinetrack.replay.tracks import load_tracks

    settings = dict(settings or {})
    check_output_file(Path(out), ANIMATION_SUFFIXES, "out")
    if tracks_path is None:
        used = [
            flag
            for flag, value in (("`target_id`", target_id), ("`log_map`", log_map))
            if value is not None
        ]
        used += ["`robots`"] if reading.get("robots") else []
        used += ["`target`"] if reading.get("target") is not None else []
        if used:
            verb = "applies" if len(used) == 1 else "apply"
            raise ConfigError(f"{', '.join(used)} {verb} only with `tracks_path` LOG")
        scenario = load_scenario(config, **settings) if config else make_scenario(settings)
        return animate(scenario, out, seed=seed, every=every, fps=fps)
    if config is not None:
        raise ConfigError(
            "`config` does not apply to a replay (`tracks_path`): the settings set it"
        )
    foreign = [k for k in settings if k not in TRACK_SETTINGS and k not in REPLAY_GRID_FIELDS]
    if foreign:
        names = ", ".join(f"`{k}`" for k in foreign)
        raise ConfigError(
            f"{names} cannot be set for a replay (`tracks_path`): taken from the data"
        )
    grid = {
        name: _number(name, settings.pop(name)) for name in REPLAY_GRID_FIELDS if name in settings
    }
    scenario, tracks = load_tracks(
        tracks_path, target_id, settings, dt=grid.get("dt", 0.1), arena_side=grid.get("arena_side"),
        map_file=log_map, map_resolution=grid.get("map_resolution"), max_gap=max_gap, **reading,
    )  # fmt: skip
    from kinetrack.replay.outputs import replay_title

    def record(scenario: Scenario, seed: int, every: int) -> dict[str, np.ndarray]:
        return replay_frames(scenario, tracks, seed, every)

    title = replay_title(Path(tracks.name).name, scenario)
    return animate(scenario, out, seed=seed, every=every, fps=fps, record=record, title=title)


def _number(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number (got {value!r})") from None
    if not math.isfinite(number):
        raise ConfigError(f"{name} must be a finite number (got {value!r})")
    return number
