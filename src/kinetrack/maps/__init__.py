"""Occupancy maps for caves and buildings (docs/model.md section 16): one rasterised grid
of free and occupied cells, from rectangles, a map file or a bundled name.

The names load their modules on first use: the scenario model needs only the map names.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from kinetrack._lazy import lazy_names

if TYPE_CHECKING:
    from kinetrack.maps.bundled import bundled_map
    from kinetrack.maps.files import load_map
    from kinetrack.maps.grid import OccupancyMap, from_rectangles
    from kinetrack.maps.names import MAP_NAMES

_HOMES = {
    "MAP_NAMES": "kinetrack.maps.names",
    "bundled_map": "kinetrack.maps.bundled",
    "load_map": "kinetrack.maps.files",
    "OccupancyMap": "kinetrack.maps.grid",
    "from_rectangles": "kinetrack.maps.grid",
}

__all__ = list(_HOMES)
__getattr__, __dir__ = lazy_names(__name__, _HOMES)
