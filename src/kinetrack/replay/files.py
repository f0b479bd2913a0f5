"""Track files: reading, checking and writing logged positions (CSV or Parquet).

File format (CSV or Parquet), one row per sample::

    t,id,x,y
    0.0,robot-1,12.5,40.1
    0.0,target,50.0,50.0
    ...

``t`` in seconds, ``x, y`` in metres; ``id`` names a robot or, for the rows whose id equals
``--target-id``, the target. Every id's times must increase. Samples need not be even or
shared between ids: every track is linearly interpolated onto the common grid
``t0, t0 + dt, ...`` where ``t0`` is the latest first sample and the grid ends at the
earliest last sample. Positions are shifted so the bounding box of all samples starts at
the origin, and the arena side is the box's larger extent unless ``arena_side`` is given
(then positions must already lie in ``[0, L]^2``). The target's velocity (for
``constant_velocity``) is its backward difference on the grid. ``n_robots`` and
``duration`` come from the data; the robot and target speeds default to their mean speeds
in the data (they set ``tau_fresh`` and X) and may be given instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kinetrack.config import ConfigError
from kinetrack.outputs import atomic_file, write_csv

REQUIRED = ("t", "id", "x", "y")


def _shown(value) -> str:
    """A cell's value as a person would write it (``nan``, not ``np.float64(nan)``)."""
    if isinstance(value, str):
        return repr(value)
    if hasattr(value, "item"):
        value = value.item()
    return str(value)


def _seconds(times: pd.Series, name: str) -> pd.Series:
    """A ``t`` column of datetimes (or datetime text) as seconds since its first sample;
    numbers are kept as they are."""
    if pd.api.types.is_datetime64_any_dtype(times) or pd.api.types.is_timedelta64_dtype(times):
        values = times
    elif (
        (times.dtype == object or pd.api.types.is_string_dtype(times))
        and len(times)
        and not _numeric_text(times.iloc[0])
    ):
        try:
            values = pd.to_datetime(times, utc=True, format="ISO8601")
        except (ValueError, TypeError):
            return times  # reported below as a non-number
    else:
        return times
    if values.isna().any():
        row = int(np.flatnonzero(values.isna().to_numpy())[0])
        raise ConfigError(f"{name}: column 't' has no time at row {row + 2}")
    return (values - values.min()).dt.total_seconds()


def _numeric_text(value) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def read_tracks(path: str | Path) -> pd.DataFrame:
    """Read and check a track file (CSV or Parquet); one clear error per problem.

    Columns ``t`` [s], ``id``, ``x`` and ``y`` [m]; a ``t`` of datetimes is read as
    seconds since the first sample.

    Examples
    --------
    >>> from pathlib import Path
    >>> from kinetrack.replay.tracks import read_tracks
    >>> _ = Path("log.csv").write_text("t,id,x,y\\n0,scout,1,1\\n0.5,scout,2,1\\n0,target,5,5\\n")
    >>> read_tracks("log.csv")["id"].unique().tolist()
    ['scout', 'target']
    """
    path = Path(path)
    name = path.name
    if not path.exists():
        raise ConfigError(f"track file {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"track file {str(path)!r} is not a file")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            frame = pd.read_parquet(path)
        elif path.suffix.lower() == ".csv":
            frame = pd.read_csv(path)
        else:
            raise ConfigError(f"{name}: file type must be .csv or .parquet (got {path.suffix!r})")
    except ConfigError:
        raise
    except Exception as exc:  # parser errors differ; report them alike
        raise ConfigError(f"{name}: cannot read tracks: {exc}".replace("\n", " ")) from None
    return check_tracks(frame, name)


def check_tracks(frame: pd.DataFrame, name: str) -> pd.DataFrame:
    """Check a track table (columns ``t, id, x, y``); one clear error per problem. A
    numeric ``z`` column is not kept (the arena is a plane): its spread [m] is, as
    ``attrs["z_spread"]`` of the table returned."""
    missing = [c for c in REQUIRED if c not in frame.columns]
    if missing:
        raise ConfigError(
            f"{name}: missing column(s) {', '.join(map(repr, missing))} "
            f"(need t, id, x, y; got {', '.join(map(str, frame.columns))})"
        )
    heights = pd.to_numeric(frame["z"], errors="coerce") if "z" in frame.columns else None
    frame = frame[list(REQUIRED)].copy()
    if heights is not None and heights.notna().any():
        frame.attrs["z_spread"] = float(heights.max() - heights.min())
    frame["t"] = _seconds(frame["t"], name)
    for column in ("t", "x", "y"):
        if pd.api.types.is_bool_dtype(frame[column]):
            raise ConfigError(f"{name}: column '{column}' must hold numbers, not booleans")
        values = pd.to_numeric(frame[column], errors="coerce")
        bad = values.isna() | ~np.isfinite(values.to_numpy(float, na_value=np.nan))
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            raise ConfigError(
                f"{name}: column '{column}' must hold finite numbers (row {row + 2}"
                f" has {_shown(frame[column].iloc[row])})"
            )
        frame[column] = values.astype(float)
    if frame["id"].isna().any():
        row = int(np.flatnonzero(frame["id"].isna().to_numpy())[0])
        raise ConfigError(f"{name}: column 'id' is empty at row {row + 2}")
    frame["id"] = frame["id"].astype(str)
    samples = samples_by_id(frame)
    for ident, (times, _, _) in samples.items():
        steps = np.diff(times)
        if (steps <= 0).any():
            at = int(np.flatnonzero(steps <= 0)[0])
            raise ConfigError(
                f"{name}: time must increase for each id: id {ident!r} goes from "
                f"t={times[at]:g} to t={times[at + 1]:g}"
            )
    return frame


def samples_by_id(frame: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each id's ``(t, x, y)`` arrays in file order, ids in order of first appearance."""
    codes, ids = pd.factorize(frame["id"], sort=False)
    order = np.argsort(codes, kind="stable")
    cuts = np.flatnonzero(np.diff(codes[order])) + 1
    columns = [frame[c].to_numpy(float)[order] for c in ("t", "x", "y")]
    parts = [np.split(column, cuts) for column in columns]
    return {str(ident): (parts[0][i], parts[1][i], parts[2][i]) for i, ident in enumerate(ids)}


def write_tracks(
    path: str | Path,
    times: np.ndarray,
    robot_pos: np.ndarray,
    target_pos: np.ndarray,
    target_id: str = "target",
) -> None:
    """Write trajectories in the track format (CSV or Parquet by suffix).

    ``times`` (steps,) [s]; ``robot_pos`` (steps, N, 2) and ``target_pos`` (steps, 2) [m].
    Robots are named ``robot-0`` ... ``robot-{N-1}``, the target ``target_id``.

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from kinetrack.replay.tracks import write_tracks
    >>> t = np.array([0.0, 1.0])
    >>> robot = np.array([[[10.0, 50.0]], [[11.0, 50.0]]])  # (steps, N = 1, 2)
    >>> write_tracks("log.parquet", t, robot, np.array([[40.0, 49.0], [40.5, 49.0]]))
    >>> pd.read_parquet("log.parquet")["id"].tolist()
    ['robot-0', 'robot-0', 'target', 'target']
    """
    rows = []
    n = robot_pos.shape[1]
    for i in range(n):
        rows.append(
            pd.DataFrame(
                {"t": times, "id": f"robot-{i}", "x": robot_pos[:, i, 0], "y": robot_pos[:, i, 1]}
            )
        )
    rows.append(
        pd.DataFrame({"t": times, "id": target_id, "x": target_pos[:, 0], "y": target_pos[:, 1]})
    )
    frame = pd.concat(rows, ignore_index=True)
    if str(path).endswith((".parquet", ".pq")):
        with atomic_file(Path(path)) as handle:
            frame.to_parquet(handle, index=False)
    else:
        write_csv(frame, Path(path))
