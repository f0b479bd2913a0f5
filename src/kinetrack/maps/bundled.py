"""Bundled maps by name (issue: caves and buildings): ``open``, ``cave`` and ``office``,
each on a square arena of a given side, each one connected free region."""

from __future__ import annotations

import numpy as np

from kinetrack.errors import ConfigError, _nearest
from kinetrack.maps.grid import OccupancyMap
from kinetrack.maps.names import MAP_NAMES

CAVE_CELLS = 128  # cells per side of a generated cave
OFFICE_CELLS = 200


def bundled_map(name: str, side: float, seed: int = 0) -> OccupancyMap:
    """The bundled map ``name`` on a ``side``-metre arena (``seed`` shapes cave and office).

    Examples
    --------
    >>> from kinetrack.maps import bundled_map
    >>> cave = bundled_map("cave", 100.0)
    >>> cave.extent, round(cave.free_area / 100.0**2, 2)  # 68% of the square is free
    ((100.0, 100.0), 0.68)
    """
    if name == "open":
        return OccupancyMap(np.zeros((1, 1), dtype=bool), float(side))
    if name == "cave":
        return OccupancyMap(cave(np.random.default_rng(seed)), side / CAVE_CELLS)
    if name == "office":
        return OccupancyMap(office(np.random.default_rng(seed)), side / OFFICE_CELLS)
    names = ", ".join(MAP_NAMES)
    raise ConfigError(f"map must be one of {names} (got {name!r}){_nearest(name, MAP_NAMES)}")


def _keep_largest(free: np.ndarray) -> np.ndarray:
    """Occupied everywhere but the largest 4-connected free region."""
    from scipy import ndimage  # scipy loads with the first map, not with the CLI

    labels, count = ndimage.label(free)
    if count == 0:
        return ~free
    sizes = np.bincount(labels.ravel())[1:]
    return labels != (1 + int(np.argmax(sizes)))


def cave(rng: np.random.Generator, cells: int = CAVE_CELLS, fill: float = 0.45) -> np.ndarray:
    """A cave by cellular automaton: a random fill of walls, five rounds of "a cell is
    wall when at least 5 of its 9-cell neighbourhood are", a solid border, and only the
    largest free region kept. Returns ``occupied`` (cells, cells)."""
    from scipy import ndimage

    wall = rng.random((cells, cells)) < fill
    kernel = np.ones((3, 3), dtype=int)
    for _ in range(5):
        neighbours = ndimage.convolve(wall.astype(int), kernel, mode="constant", cval=1)
        wall = neighbours >= 5
    wall[0, :] = wall[-1, :] = wall[:, 0] = wall[:, -1] = True
    return _keep_largest(~wall)


def office(rng: np.random.Generator, cells: int = OFFICE_CELLS) -> np.ndarray:
    """An office floor: a corridor cross through the middle, three rooms in each quarter
    separated by one-cell walls, and a two-cell door from every room to the horizontal
    corridor (door places from ``rng``). Returns ``occupied`` (cells, cells)."""
    wall = np.zeros((cells, cells), dtype=bool)
    half = cells // 2
    width = max(4, cells // 20)
    low, high = half - width // 2, half + width // 2  # corridor cells: low .. high - 1
    wall[low - 1, :] = wall[high, :] = True
    wall[:, low - 1] = wall[:, high] = True
    wall[low:high, :] = False
    wall[:, low:high] = False
    for first, last in ((1, low - 1), (high + 1, cells - 1)):  # the quarters' columns
        bounds = np.linspace(first, last, 4).astype(int)
        for divider in bounds[1:-1]:
            wall[1 : low - 1, divider] = True
            wall[high + 1 : cells - 1, divider] = True
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            for facing in (low - 1, high):
                door = int(rng.integers(a + 1, max(a + 2, b - 2)))
                wall[facing, door : door + 2] = False
    wall[0, :] = wall[-1, :] = wall[:, 0] = wall[:, -1] = True
    return _keep_largest(~wall)
