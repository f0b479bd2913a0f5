"""Where results are written: checks made before any work starts, so that a run is never
computed only to fail at the write, one helper that claims an output directory, and the
one way a file is written.

Files are written only where the user said, never through a symbolic link: an output
that is a link, or a folder of ours holding one, is refused before any work; every file
is first written to a new temporary file with an unpredictable name beside it (created
with ``O_EXCL``, never following a link) and then renamed into place, so a reader never
sees half a file and a link planted under the final name is replaced, not followed.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from kinetrack.errors import ConfigError

TEMP_PREFIX = ".kinetrack-"
TEMP_SUFFIX = ".tmp"


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


FILE_MODE = _file_mode()
"""Permissions of a written file: what ``open`` would give (mkstemp alone gives 0600)."""


def refuse_link(path: Path, param: str) -> None:
    """Refuse ``path`` when it is a symbolic link (kinetrack writes through none)."""
    if os.path.islink(path):
        raise ConfigError(
            f"{param} {str(path)!r} is a symbolic link; kinetrack writes no file through a "
            "link (nothing was written): give a real path",
            param=param,
        )


def refuse_links_inside(directory: Path, param: str) -> None:
    """Refuse ``directory`` when it, or anything inside it, is a symbolic link."""
    refuse_link(directory, param)
    if not directory.is_dir():
        return
    for root, folders, files in os.walk(directory, followlinks=False):
        for name in (*folders, *files):
            entry = Path(root) / name
            if entry.is_symlink():
                raise ConfigError(
                    f"{param} {str(directory)!r} holds a symbolic link, "
                    f"{str(entry.relative_to(directory))!r}; kinetrack writes no file "
                    "through a link (nothing was written): remove it or choose another "
                    "directory",
                    param=param,
                )


def _temporary_beside(path: Path, journal: Path | None) -> tuple[int, Path]:
    descriptor, name = tempfile.mkstemp(
        dir=path.parent, prefix=f"{TEMP_PREFIX}{path.name}.", suffix=TEMP_SUFFIX
    )
    try:
        os.fchmod(descriptor, FILE_MODE)
        if journal is not None:  # appended to, never through a link planted in its place
            flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
            with os.fdopen(os.open(journal, flags, FILE_MODE), "a") as record:
                record.write(f"{os.path.relpath(name, journal.parent)}\n")
    except BaseException:
        os.close(descriptor)
        os.unlink(name)
        raise
    return descriptor, Path(name)


@contextlib.contextmanager
def atomic_file(path: Path, mode: str = "wb", journal: Path | None = None) -> Iterator[IO]:
    """Open a new temporary file beside ``path`` for writing; on success it is renamed to
    ``path``, on failure removed. The temporary name is unpredictable and the file is
    created exclusively (``O_EXCL``: a planted file or link is never opened). With
    ``journal``, the temporary file's name is recorded there first, so that a later
    resume removes what a killed process left, and nothing else."""
    path = Path(path)
    descriptor, temporary = _temporary_beside(path, journal)
    try:
        with os.fdopen(descriptor, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Like :func:`atomic_file`, for a writer that takes a file name (ffmpeg): yields the
    new temporary file's path."""
    path = Path(path)
    descriptor, temporary = _temporary_beside(path, None)
    os.close(descriptor)
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def remove_journalled(journal: Path) -> list[Path]:
    """Remove the temporary files ``journal`` records that still exist as regular files
    (what a killed process left), then empty the journal; return what was removed."""
    if not journal.is_file() or journal.is_symlink():
        return []
    removed = []
    for line in journal.read_text().splitlines():
        leftover = journal.parent / line.strip()
        name = leftover.name
        inside = journal.parent.resolve() in leftover.resolve().parents
        ours = name.startswith(TEMP_PREFIX) and name.endswith(TEMP_SUFFIX)
        if line.strip() and inside and ours and leftover.is_file() and not leftover.is_symlink():
            leftover.unlink()
            removed.append(leftover)
    with atomic_file(journal, "w"):
        pass
    return removed


def require_writable(directory: Path, param: str = "directory") -> None:
    """Refuse a directory this process cannot write into (read-only, or a full disk)."""
    try:
        descriptor, name = tempfile.mkstemp(dir=directory, prefix=f"{TEMP_PREFIX}write-test-")
        os.close(descriptor)
        os.unlink(name)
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
    refuse_link(path, param)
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
    refuse_link(out, param)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{param} {str(out)!r} exists and is not a directory", param=param)
    if not out.exists():
        return
    if (out / marker).exists():  # ours: walked for links (a foreign folder is not walked)
        refuse_links_inside(out, param)
        return
    try:
        entries = list(out.iterdir())  # one level: a large foreign folder is not walked
        for entry in entries:
            if entry.is_symlink():
                refuse_links_inside(out, param)  # says which entry
        foreign = [p for p in entries if not _leftover(p, leftovers or {})]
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
    refuse_links_inside(out, param)  # what a first attempt left: a lock, empty folders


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
    write_text(out / marker, f"written by kinetrack ({what})\n")
    return out


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through :func:`atomic_file`."""
    with atomic_file(Path(path), "w") as handle:
        handle.write(text)
    return Path(path)


def write_csv(frame, path: Path) -> Path:
    """Write a table as CSV through :func:`atomic_file`."""
    with atomic_file(Path(path), "w") as handle:
        frame.to_csv(handle, index=False)
    return Path(path)
