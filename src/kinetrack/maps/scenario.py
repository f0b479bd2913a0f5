"""A scenario's map (docs/model.md section 16): which of ``obstacles``, ``map_name`` and
``map_file`` gives it, checked at the edge, and the grid the engine uses."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from kinetrack.codes import ROBOT_MOTIONS, TARGET_MOTIONS

if TYPE_CHECKING:  # the grid modules load with the first map, not with the scenario model
    from kinetrack.maps.grid import OccupancyMap

MAP_FIELDS = ("obstacles", "map_name", "map_file")
MAP_KEYS = (*MAP_FIELDS, "map_seed", "map_resolution", "line_of_sight")
"""Every scenario field of the map (config files only; recorded only with a map)."""
MAP_MOTIONS = {"robot_motion": ROBOT_MOTIONS, "target_motion": TARGET_MOTIONS}
"""Motions that know about obstacles; the others are refused with a map."""


@functools.lru_cache(maxsize=16)
def _file_map(path: str, stamp: float, resolution: float | None) -> OccupancyMap:
    from kinetrack.maps.files import load_map

    return load_map(path, resolution)


def file_map(path: str, resolution: float | None) -> OccupancyMap:
    """A map file's grid (read once per file version)."""
    resolved = Path(path).expanduser()
    stamp = resolved.stat().st_mtime if resolved.is_file() else 0.0
    return _file_map(str(resolved), stamp, resolution)


def fill_map_side(data: dict[str, Any]) -> dict[str, Any]:
    """With ``map_file``, the arena is the map's extent: ``arena_side`` is set from it (a
    square map is required; an ``arena_side`` given as well must agree)."""
    path, resolution = data.get("map_file"), data.get("map_resolution")
    if not isinstance(path, str) or not path:
        return data  # absent, or not text: the field's own check reports it
    if resolution is not None and (
        isinstance(resolution, bool)
        or not isinstance(resolution, (int, float))
        or not 0 < resolution < float("inf")
    ):
        return data  # map_resolution's own check reports it
    grid = file_map(path, resolution)
    width, height = grid.extent
    if abs(width - height) > 1e-9 * max(width, height):
        raise ValueError(f"map_file must hold a square map (got {width:g} x {height:g} m)")
    given = data.get("arena_side")
    if given is not None and abs(float(given) - width) > 1e-9 * width:
        raise ValueError(
            f"arena_side must equal the map's extent {width:g} m with map_file (got {given})"
        )
    return {**data, "arena_side": width}


def check_map_fields(scenario) -> None:
    """One map source at most, and motions that know about obstacles (ValueError)."""
    given = [name for name in MAP_FIELDS if getattr(scenario, name) is not None]
    if len(given) > 1:
        raise ValueError(f"give one of obstacles, map_name, map_file (got {', '.join(given)})")
    if scenario.line_of_sight and not given:
        raise ValueError(
            "line_of_sight needs a map to block the line: give obstacles, map_name or "
            "map_file (got none; without a map every line is clear)"
        )
    if scenario.occupancy is None:  # built once: the scenario caches it
        return
    motions = {"robot_motion": {g.robot_motion for g in scenario.team_groups}}
    motions["target_motion"] = {scenario.target_motion}
    for field, used in motions.items():
        for motion in sorted(used):
            if motion not in MAP_MOTIONS[field]:
                allowed = ", ".join(repr(m) for m in MAP_MOTIONS[field])
                raise ValueError(
                    f"{field} must be {allowed} with a map (got {motion!r}; the others do "
                    "not know about obstacles yet)"
                )
    point = scenario.rendezvous_point
    if point is not None and "rendezvous" in motions["robot_motion"]:
        if not scenario.occupancy.is_free(*point):
            raise ValueError(
                f"rendezvous_point must lie in free space on the map (got [{point[0]:g}, "
                f"{point[1]:g}], an occupied cell)"
            )


def default_meeting_point(scenario) -> tuple[float, float]:
    """The arena centre; on a map whose centre cell is occupied, the centre of the free
    cell nearest to it (ties to the lowest row, then column)."""
    centre = (scenario.arena_side / 2.0, scenario.arena_side / 2.0)
    grid = scenario.occupancy
    if grid is None or grid.is_free(*centre):
        return centre
    rows, cols = np.nonzero(~grid.occupied)
    x = (cols + 0.5) * grid.resolution
    y = (rows + 0.5) * grid.resolution
    nearest = int(np.argmin((x - centre[0]) ** 2 + (y - centre[1]) ** 2))
    return float(x[nearest]), float(y[nearest])


def scenario_map(scenario) -> OccupancyMap | None:
    """The scenario's grid, or None without a map or with one that has no obstacle (an
    empty map is the empty arena, value for value)."""
    from kinetrack.maps.bundled import bundled_map
    from kinetrack.maps.grid import from_rectangles

    if scenario.obstacles is not None:
        grid = from_rectangles(scenario.arena_side, scenario.obstacles, scenario.map_resolution)
    elif scenario.map_name is not None:
        grid = bundled_map(scenario.map_name, scenario.arena_side, scenario.map_seed)
    elif scenario.map_file is not None:
        grid = file_map(scenario.map_file, scenario.map_resolution)
    else:
        return None
    if not grid.occupied.any():
        return None
    if grid.free_area <= 0.0:
        raise ValueError("the map must have free space to move in (every cell is occupied)")
    return grid
