"""Occupancy maps for caves and buildings (docs/model.md section 16): one rasterised grid
of free and occupied cells, from rectangles, a map file or a bundled name."""

from kinetrack.maps.bundled import MAP_NAMES, bundled_map
from kinetrack.maps.files import load_map
from kinetrack.maps.grid import OccupancyMap, from_rectangles

__all__ = ["MAP_NAMES", "OccupancyMap", "bundled_map", "from_rectangles", "load_map"]
