"""Map files (docs/model.md section 16): a ROS ``map_server`` YAML beside a PGM or PNG,
or a PNG, PGM or NPY with a resolution."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from kinetrack.errors import ConfigError, _show
from kinetrack.maps.grid import OccupancyMap

ROS_DEFAULTS = {"occupied_thresh": 0.65, "free_thresh": 0.196, "negate": 0}


def from_image(pixels: np.ndarray, resolution: float, settings: dict | None = None) -> OccupancyMap:
    """A map from greyscale ``pixels`` (0-255, row 0 at the top; colour pixels, (rows,
    cols, 3 or 4), by the mean of red, green and blue) with the ROS thresholds."""
    values = {**ROS_DEFAULTS, **(settings or {})}
    grey = np.asarray(pixels, dtype=float)
    if grey.ndim == 3:
        grey = grey[..., :3].mean(axis=2)
    occupancy = grey / 255.0 if values["negate"] else (255.0 - grey) / 255.0
    # map_server's order: above occupied_thresh is occupied, whatever free_thresh says
    free = (occupancy < float(values["free_thresh"])) & ~(
        occupancy > float(values["occupied_thresh"])
    )
    return OccupancyMap(np.flipud(~free).copy(), float(resolution))


def load_map(path: str | Path, resolution: float | None = None) -> OccupancyMap:
    """A map file: a ROS ``map_server`` YAML, or a PNG/PGM/NPY with ``resolution``.
    A file that cannot be read gives one :class:`ConfigError` naming it.

    Examples
    --------
    >>> import numpy as np
    >>> from kinetrack.maps import load_map
    >>> cells = np.zeros((20, 20), dtype=np.uint8)
    >>> cells[:, 10] = 1  # non-zero cells are occupied
    >>> np.save("wall.npy", cells)
    >>> wall = load_map("wall.npy", resolution=0.5)
    >>> wall.extent, wall.free_area
    ((10.0, 10.0), 95.0)
    """
    import yaml

    try:
        return _load_map(Path(path), resolution)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        if isinstance(exc, ConfigError):
            raise
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"map_file {Path(path).name!r} cannot be read ({reason})") from None


NUMBER_KEYS = ("resolution", "occupied_thresh", "free_thresh")
MAP_MODES = ("trinary", "scale")
"""map_server modes read: both give the same free cells (they differ only in the shades of
the cells that are not free, which count as occupied here)."""


def _number(value):
    """A YAML number; YAML 1.1 reads ``5e-1`` (no dot) as text, so numeric text is read as
    the number it spells."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    return value


SIXTEEN_BIT_MODES = ("I", "I;16", "I;16B", "I;16L", "I;16N")
"""Pillow's modes of 16-bit grey PNGs and PGMs (a PGM of any maxval above 255 comes
scaled to 0-65535)."""


def read_pixels(image: Path, name: str) -> np.ndarray:
    """The shade of each pixel of a PNG or PGM on the 0-255 scale, as map_server reads it
    (float, row 0 at the top): a grey as it is, a 16-bit grey scaled by 255 / 65535, and a
    colour (a palette's too) as the mean of its red, green and blue, alpha not read. The
    size is checked from the header before a byte of it is decoded (a decompression bomb
    is refused, not decoded)."""
    import warnings

    from PIL import Image

    from kinetrack.maps.grid import require_cells

    with warnings.catch_warnings():
        warnings.simplefilter("error", Image.DecompressionBombWarning)
        try:
            with Image.open(image) as picture:
                width, height = picture.size
                require_cells(float(width) * float(height), f"map_file {name}")
                if picture.mode in SIXTEEN_BIT_MODES:  # "L" would clip every grey past 255
                    return np.asarray(picture, dtype=float) * (255.0 / 65535.0)
                if picture.mode in ("1", "L"):
                    return np.asarray(picture.convert("L"), dtype=float)
                # not Pillow's luma (0.299 R + 0.587 G + 0.114 B): yellow would be free
                return np.asarray(picture.convert("RGB"), dtype=float).mean(axis=2)
        except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
            raise ConfigError(f"map_file {name} is too large to decode ({exc})") from None


def map_file_digest(path: str | Path) -> str:
    """SHA-256 (hex) of what a ``map_file`` holds: its bytes and, for a ``map_server``
    YAML, those of the image it names. A file that cannot be read gives "" (the run
    that loads it says why)."""
    import hashlib

    from kinetrack.errors import read_yaml

    path = Path(path)
    digest = hashlib.sha256()
    try:
        text = path.read_bytes()
        digest.update(text)
        if path.suffix.lower() in (".yaml", ".yml"):
            spec = read_yaml(text.decode(), f"map_file {path.name}") or {}
            if isinstance(spec, dict) and isinstance(spec.get("image"), str):
                digest.update((path.parent / spec["image"]).read_bytes())
    except (OSError, UnicodeDecodeError, ConfigError):
        return ""
    return digest.hexdigest()


def _load_map(path: Path, resolution: float | None) -> OccupancyMap:
    from kinetrack.errors import read_yaml

    if not path.is_file():
        raise ConfigError(f"map_file {str(path)!r} does not exist or is not a file")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        spec = read_yaml(path.read_text(), f"map_file {path.name}") or {}
        if not isinstance(spec, dict):
            raise ConfigError(f"map_file {path.name} must be a YAML mapping (got {_show(spec)})")
        for key in ("image", "resolution"):
            if key not in spec:
                raise ConfigError(f"map_file {path.name}: {key} is required")
        if not isinstance(spec["image"], str) or not spec["image"].strip():
            raise ConfigError(
                f"map_file {path.name}: image must be the image file's name "
                f"(got {_show(spec['image'])})"
            )
        mode = spec.get("mode", "trinary")
        if mode not in MAP_MODES:
            raise ConfigError(
                f"map_file {path.name}: mode must be one of {', '.join(map(repr, MAP_MODES))} "
                f"(got {_show(mode)}); a 'raw' map holds occupancy values, not greys: save it "
                "as a trinary or scale map"
            )
        negate = spec.get("negate", 0)
        if isinstance(negate, bool) or negate not in (0, 1):
            raise ConfigError(f"map_file {path.name}: negate must be 0 or 1 (got {_show(negate)})")
        spec = {k: _number(v) if k in NUMBER_KEYS else v for k, v in spec.items()}
        origin = spec.get("origin", [0, 0, 0])
        if (
            not isinstance(origin, list)
            or not 2 <= len(origin) <= 3
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in origin
            )
        ):
            raise ConfigError(
                f"map_file {path.name}: origin must be [x, y, yaw] in finite numbers "
                f"(got {origin!r})"
            )
        if len(origin) > 2 and float(origin[2]) != 0.0:
            raise ConfigError(f"map_file {path.name}: origin yaw must be 0 (got {origin[2]})")
        image = path.parent / spec["image"]
        if not image.is_file():
            raise ConfigError(f"map_file {path.name}: image {str(image)!r} does not exist")
        if image.suffix.lower() not in (".png", ".pgm"):
            raise ConfigError(
                f"map_file {path.name}: image must be a .png or .pgm file (got {image.name!r})"
            )
        cell = spec["resolution"]
        if isinstance(cell, bool) or not isinstance(cell, (int, float)) or not 0 < cell < 1e9:
            raise ConfigError(f"map_file {path.name}: resolution must be > 0 (got {cell!r})")
        for key in ("occupied_thresh", "free_thresh"):
            value = spec.get(key, ROS_DEFAULTS[key])
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not 0 <= value <= 1
            ):
                raise ConfigError(
                    f"map_file {path.name}: {key} must be between 0 and 1 (got {value!r})"
                )
        grid = from_image(read_pixels(image, path.name), float(cell), spec)
        return dataclasses.replace(grid, origin=(float(origin[0]), float(origin[1])))
    if resolution is None:
        raise ConfigError(
            f"map_resolution is required for {path.name} (an image or array has no cell "
            "side of its own)"
        )
    if not resolution > 0:
        raise ConfigError(f"map_resolution must be > 0 for {path.name} (got {resolution})")
    if suffix == ".npy":
        from kinetrack.maps.grid import require_cells

        grid = np.load(path, allow_pickle=False, mmap_mode="r")  # the header first
        require_cells(float(grid.size), f"map_file {path.name}")
        if grid.ndim != 2:
            raise ConfigError(f"map_file {path.name} must hold a 2-D array (got {grid.ndim}-D)")
        return OccupancyMap(np.flipud(grid != 0).copy(), float(resolution))
    if suffix in (".png", ".pgm"):
        return from_image(read_pixels(path, path.name), float(resolution))
    raise ConfigError(f"map_file must be a .yaml, .png, .pgm or .npy file (got {path.name!r})")
