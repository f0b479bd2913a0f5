"""Where results are written: checks made before any work starts, so that a run is never
computed only to fail at the write, and one helper that claims an output directory."""

from __future__ import annotations

import os
from pathlib import Path

from kinetrack.config import ConfigError


def require_writable(directory: Path, param: str = "directory") -> None:
    """Refuse a directory this process cannot write into (read-only, or a full disk)."""
    probe = directory / f".kinetrack-write-test-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(
            f"{param} {str(directory)!r} cannot be written ({exc.strerror})", param=param
        ) from None


def check_output_file(path: Path, suffixes: tuple[str, ...], param: str) -> Path:
    """Refuse an output file of the wrong type, or one that cannot be written, before the
    work that produces it. Creates missing parent directories."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        allowed = " or ".join(suffixes)
        raise ConfigError(f"{param} must be a {allowed} file (got {str(path)!r})", param=param)
    if path.is_dir():
        raise ConfigError(f"{param} {str(path)!r} is a directory, not a file", param=param)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"{param} {str(path)!r}: its folder cannot be created ({exc.strerror})", param=param
        ) from None
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{param} {str(path)!r} cannot be overwritten", param=param)
    require_writable(path.parent, param)
    return path


def check_claimable(
    out: Path,
    marker: str,
    what: str,
    param: str = "directory",
    leftovers: dict[str, str] | None = None,
) -> None:
    """Refuse ``out`` unless it is missing, empty, or ours: it holds ``marker``. Entries
    named in ``leftovers`` (``{name: "folder" | "file"}``: an empty folder or a lock file
    that a first attempt left) do not count."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{param} {str(out)!r} exists and is not a directory", param=param)
    if not out.exists() or (out / marker).exists():
        return
    try:
        foreign = [p for p in out.iterdir() if not _leftover(p, leftovers or {})]
    except OSError as exc:
        raise ConfigError(
            f"{param} {str(out)!r} cannot be read ({exc.strerror})", param=param
        ) from None
    if foreign:
        raise ConfigError(
            f"{param} {str(out)!r} is not empty and is not a kinetrack {what} directory; "
            "choose a new or empty one (nothing was written)",
            param=param,
        )


def _leftover(entry: Path, leftovers: dict[str, str]) -> bool:
    """An entry a first attempt may leave: an empty ``"folder"`` or a ``"file"``, by name."""
    kind = leftovers.get(entry.name)
    if kind == "folder":
        return entry.is_dir() and not any(entry.iterdir())
    return kind == "file" and entry.is_file()


def claim_directory(out: str | Path, marker: str, what: str, param: str = "directory") -> Path:
    """Make ``out`` a directory of ours, refusing one that holds anything else.

    A directory is ours when it does not exist, is empty, or carries ``marker`` (a file
    written here the first time). Anything else is refused so that no file of the
    user's is overwritten; an unwritable directory is refused before any work.
    """
    out = Path(out)
    check_claimable(out, marker, what, param)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"{param} {str(out)!r} cannot be created ({exc.strerror})", param=param
        ) from None
    require_writable(out, param)
    (out / marker).write_text(f"written by kinetrack ({what})\n")
    return out


def write_csv(frame, path: Path) -> Path:
    """Write a table as CSV atomically (a temporary file beside it, then a rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    frame.to_csv(tmp, index=False)
    tmp.replace(path)
    return path
