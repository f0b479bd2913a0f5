"""The results store: a directory of Parquet parts beside the study definition.

Layout of ``DIR``::

    study.json            the study definition (canonical JSON) and its fingerprint
    parts/part-NNNNNN.parquet   one row per finished run, written in batches
    results.parquet       every run, sorted; written when the study completes
    contacts/part-NNNNNN.parquet, contacts.parquet
                          with ``contacts = true``: the runs' contact logs (one row per
                          contact, keyed by ``run_id``), written before the matching part

Every file is written to a new temporary file with an unpredictable name in the same
directory and then renamed (:func:`kinetrack.outputs.atomic_file`), so a killed process
never leaves a file that reads as complete but is not. Each temporary name is recorded
in ``.journal`` first; a resume removes the recorded leftovers and nothing else. A store
that is, or holds, a symbolic link is refused: nothing is written outside it.

A run is identified by ``run_id = "condition/protocol/replicate"``; resuming skips the
ids already present in any part, and reading drops any duplicate id, so no run is ever
counted twice. A part that cannot be read (cut short by a full disk or a killed copy) is
moved to ``parts/corrupt/`` when the study resumes, and its runs are computed again.
``.lock`` is held with ``flock`` by the one process that owns the store.
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from kinetrack.config import ConfigError
from kinetrack.outputs import (
    atomic_file,
    check_claimable,
    refuse_links_inside,
    remove_journalled,
    require_writable,
)
from kinetrack.studies.spec import Study, make_study

STUDY_FILE = "study.json"
PARTS_DIR = "parts"
RESULTS_FILE = "results.parquet"
LOCK_FILE = ".lock"
JOURNAL_FILE = ".journal"  # the temporary files being written (what a resume may remove)
CORRUPT_DIR = "corrupt"
CONTACTS_DIR = "contacts"
CONTACTS_FILE = "contacts.parquet"
CONTACT_KEY = "_contacts"  # a record's contact log on its way from a worker to the store
SORT_KEYS = ["condition", "protocol", "replicate"]


def _atomic_write_bytes(path: Path, data: bytes, journal: Path | None = None) -> None:
    with atomic_file(path, "wb", journal) as handle:
        handle.write(data)


def _atomic_write_table(path: Path, frame: pd.DataFrame, journal: Path | None = None) -> None:
    table = pa.Table.from_pandas(frame, preserve_index=False)
    with atomic_file(path, "wb", journal) as handle:
        pq.write_table(table, handle)


class ResultStore:
    """Resumable, append-only store of one study's run records in ``directory``.

    One process at a time owns a store: :meth:`open` takes an exclusive OS lock
    (``flock``) on ``DIR/.lock``, which the kernel releases when the owner exits, however
    it exits; a second process is refused while the first lives.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.parts = self.directory / PARTS_DIR
        self.contact_parts = self.directory / CONTACTS_DIR
        self._next_part = 0
        self._lock_handle = None
        self.quarantined: list[Path] = []
        self._opened: tuple[int, set[str]] | None = None  # the next part and ids at open

    # ---- opening ----------------------------------------------------------------------
    def open(self, study: Study) -> set[str]:
        """Prepare the directory for ``study``; return the ids of runs already done.

        Refuses (``ConfigError``) a non-empty directory that holds another study or
        files that are not a kinetrack store, and one that cannot be written. Nothing is
        overwritten. Parts that cannot be read are moved to ``parts/corrupt/`` (listed in
        :attr:`quarantined`); their runs are not done and will be computed again.
        """
        d = self.directory
        self._check_claimable()
        try:
            d.mkdir(parents=True, exist_ok=True)
            refuse_links_inside(d, "directory")  # nothing is written through a link
            self.parts.mkdir(exist_ok=True)
        except OSError as exc:
            raise ConfigError(
                f"directory {str(d)!r} cannot be created ({exc.strerror})", param="directory"
            ) from None
        require_writable(d)
        self._lock()
        try:
            self._check_claimable()  # again, now that no other process can change it
            saved = d / STUDY_FILE
            if saved.exists():
                previous = self.saved_study()
                if previous.fingerprint() != study.fingerprint():
                    raise ConfigError(
                        f"directory {str(d)!r} holds study {previous.name!r} with another "
                        f"definition ({_differences(previous, study)}); use a new directory "
                        f"to run {study.name!r}, nothing was changed",
                        param="directory",
                    )
                _check_maps(d, json.loads(saved.read_text()).get(MAPS_KEY) or {})
            else:
                payload = {"fingerprint": study.fingerprint(), "study": study.canonical()}
                if study.map_files():
                    payload[MAPS_KEY] = map_digests(study.map_files())
                _atomic_write_bytes(saved, json.dumps(payload, indent=2).encode(), self.journal)
            remove_journalled(self.journal)  # what a killed write left, and only that
            existing = sorted(self.parts.glob("part-*.parquet"))
            logs = sorted(self.contact_parts.glob("part-*.parquet"))
            numbers = [int(path.stem.split("-")[1]) for path in [*existing, *logs]]
            if numbers:
                self._next_part = max(numbers) + 1
            # a part whose contact log is unreadable is recomputed with it
            _, bad_logs = _read_ids(logs)
            paired = {self.parts / path.name for path in bad_logs}
            self.quarantined = [_quarantine(path) for path in bad_logs]
            self.quarantined += [_quarantine(path) for path in paired if path.exists()]
            existing = sorted(self.parts.glob("part-*.parquet"))
            ids, bad = _read_ids(existing)
            self.quarantined += [_quarantine(path) for path in bad]
            if self.quarantined:
                (d / RESULTS_FILE).unlink(missing_ok=True)  # rebuilt from the parts at the end
            self._opened = (self._next_part, set(ids))
            return set(ids)
        except BaseException:
            self.close()
            raise

    @property
    def journal(self) -> Path:
        return self.directory / JOURNAL_FILE

    def _check_claimable(self) -> None:
        leftovers = {
            LOCK_FILE: "file",
            JOURNAL_FILE: "file",
            PARTS_DIR: "folder",
            CONTACTS_DIR: "folder",
        }
        check_claimable(self.directory, STUDY_FILE, "study store", leftovers=leftovers)

    def saved_study(self) -> Study:
        """The study definition saved in the directory."""
        return saved_study(self.directory)

    def _lock(self) -> None:
        path = self.directory / LOCK_FILE
        try:  # never through a link planted as .lock
            flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
            handle = os.fdopen(os.open(path, flags, 0o644), "r+")
        except OSError as exc:
            raise ConfigError(
                f"directory {str(self.directory)!r} cannot be locked ({exc.strerror})",
                param="directory",
            ) from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            owner = handle.read().strip() or "another process"
            handle.close()
            raise ConfigError(
                f"directory {str(self.directory)!r} is in use by {owner}; wait for it or stop it",
                param="directory",
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}")
        handle.flush()
        self._lock_handle = handle

    def close(self) -> None:
        """Release the directory lock."""
        if self._lock_handle is not None:
            self._lock_handle.close()  # closing the descriptor releases the flock
            self._lock_handle = None

    # ---- writing ----------------------------------------------------------------------
    def write_batch(self, records: list[dict[str, Any]]) -> None:
        """Append finished runs as one new part file (atomic)."""
        if not records:
            return
        logs = [r.pop(CONTACT_KEY) for r in records if CONTACT_KEY in r]
        frame = pd.DataFrame(records)
        path = self.parts / f"part-{self._next_part:06d}.parquet"
        try:
            if logs:  # first, so that no part of runs is ever without its contacts
                self.contact_parts.mkdir(exist_ok=True)
                _atomic_write_table(self.contact_parts / path.name, pd.concat(logs), self.journal)
            _atomic_write_table(path, frame, self.journal)
        except OSError as exc:
            raise ConfigError(
                f"directory {str(self.directory)!r}: cannot write a part of {len(records)} "
                f"finished runs ({exc.strerror or exc}); the parts written before are intact: "
                "make room and run the same command to resume (those runs are computed again)",
                param="directory",
            ) from None
        self._next_part += 1

    def finalize(self) -> pd.DataFrame:
        """Write ``results.parquet`` (every run, sorted), and ``contacts.parquet`` when the
        runs logged contacts, and return the run table. A store that a finalize already
        completed, and that no part has joined since, is read, not written again."""
        current = self._finalized()
        if current is not None:
            return current
        frame = read_parts(self.directory)
        try:
            if self.contact_parts.is_dir():
                logs = read_contact_parts(self.directory)
                _atomic_write_table(self.directory / CONTACTS_FILE, logs, self.journal)
            _atomic_write_table(self.directory / RESULTS_FILE, frame, self.journal)
        except OSError as exc:
            raise ConfigError(
                f"directory {str(self.directory)!r}: cannot write {RESULTS_FILE} "
                f"({exc.strerror or exc}); every run is saved in {PARTS_DIR}/: make room and "
                "run the same command to finish",
                param="directory",
            ) from None
        return frame

    def _finalized(self) -> pd.DataFrame | None:
        """``results.parquet`` as the last finalize wrote it, if it is still the table of
        the parts: nothing was written or moved since :meth:`open`, it is no older than any
        part (and ``contacts.parquet`` than any contact part) and it holds exactly the run
        ids of the parts; else None."""
        if self._opened is None or self.quarantined or self._next_part != self._opened[0]:
            return None
        checks = [
            (self.directory / RESULTS_FILE, self.parts),
            (self.directory / CONTACTS_FILE, self.contact_parts),
        ]
        try:
            for final, folder in checks:
                parts = sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []
                if not parts and final.name == CONTACTS_FILE:
                    continue
                written = final.stat().st_mtime_ns
                if any(part.stat().st_mtime_ns > written for part in parts):
                    return None
            frame = pq.read_table(self.directory / RESULTS_FILE).to_pandas()
        except (OSError, pa.ArrowException):
            return None
        if len(frame) != len(self._opened[1]) or set(frame["run_id"]) != self._opened[1]:
            return None
        return frame

    def done_ids(self) -> list[str]:
        """Run ids present in the readable parts."""
        return _read_ids(sorted(self.parts.glob("part-*.parquet")))[0]


MAPS_KEY = "map_digests"
"""The key of ``study.json`` that holds the contents' digest of each ``map_file`` the
study names, taken when the store was made: the definition holds only their paths."""


def map_digests(paths: list[str]) -> dict[str, str]:
    """Each map file's digest (:func:`~kinetrack.maps.files.map_file_digest`)."""
    from kinetrack.maps.files import map_file_digest  # only for a study with map files

    return {path: map_file_digest(path) for path in paths}


def _check_maps(directory: Path, saved: dict[str, str]) -> None:
    """Refuse a store whose runs were made on maps that the same paths no longer hold:
    runs on the edited map would join the others' table silently."""
    if not isinstance(saved, dict) or not all(isinstance(v, str) for v in saved.values()):
        raise ConfigError(f"{directory / STUDY_FILE} is damaged: {MAPS_KEY} is not a table")
    now = map_digests(list(saved))
    changed = [path for path, digest in saved.items() if now[path] != digest]
    if changed:
        raise ConfigError(
            f"map_file {changed[0]!r} no longer holds the map the runs in "
            f"{str(directory)!r} were made on (it was edited, or the path now names another "
            "file); use a new directory, nothing was changed"
        )


def saved_study(directory: str | Path) -> Study:
    """The study definition saved in ``directory``, or one clear error if it is unreadable."""
    path = Path(directory) / STUDY_FILE
    if not Path(directory).is_dir():
        raise ConfigError(
            f"directory {str(directory)!r} does not exist or is not a directory",
            param="directory",
        )
    try:
        payload = json.loads(path.read_text())
        definition = payload["study"]
    except FileNotFoundError:
        raise ConfigError(
            f"directory {str(directory)!r} holds no kinetrack study (no {STUDY_FILE})",
            param="directory",
        ) from None
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(
            f"{path} is damaged or not a kinetrack study file ({type(exc).__name__}); "
            "move it away to start the study afresh"
        ) from None
    if not isinstance(definition, dict):
        raise ConfigError(f"{path} is damaged: 'study' is not a table")
    return make_study(definition, where=f"{path}: ")


def _read_ids(paths: list[Path]) -> tuple[list[str], list[Path]]:
    """Run ids of the readable parts, and the parts that cannot be read."""
    ids: list[str] = []
    bad: list[Path] = []
    for path in paths:
        try:
            ids += pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist()
        except (pa.ArrowException, OSError, KeyError):
            bad.append(path)
    return ids, bad


def _quarantine(path: Path) -> Path:
    """Move an unreadable part to ``parts/corrupt/`` (never delete a user's bytes)."""
    folder = path.parent / CORRUPT_DIR
    folder.mkdir(exist_ok=True)
    target = folder / path.name
    counter = 1
    while target.exists():
        target = folder / f"{path.stem}.{counter}{path.suffix}"
        counter += 1
    path.replace(target)
    return target


def _differences(old: Study, new: Study) -> str:
    a, b = old.canonical(), new.canonical()
    keys = [k for k in a if a.get(k) != b.get(k)]
    return "differs in " + ", ".join(keys) if keys else "differs"


def read_parts(directory: str | Path, unreadable: list[Path] | None = None) -> pd.DataFrame:
    """Every run recorded in ``directory``'s parts, one row per run id, sorted.

    Parts that cannot be read are skipped and appended to ``unreadable`` when given.
    """
    parts = sorted((Path(directory) / PARTS_DIR).glob("part-*.parquet"))
    frames = []
    for path in parts:
        try:
            frames.append(pq.read_table(path).to_pandas())
        except (pa.ArrowException, OSError):
            if unreadable is not None:
                unreadable.append(path)
    if not frames:
        return pd.DataFrame()
    frame = pd.concat(frames, ignore_index=True)
    frame = frame.drop_duplicates("run_id", keep="first")
    return frame.sort_values(SORT_KEYS, kind="stable").reset_index(drop=True)


def read_contact_parts(directory: str | Path) -> pd.DataFrame:
    """Every run's contact log from ``directory``'s contact parts: for each run id the rows
    of the first part that holds it (a run computed twice logs the same contacts)."""
    frames = []
    seen: set[str] = set()
    for path in sorted((Path(directory) / CONTACTS_DIR).glob("part-*.parquet")):
        try:
            frame = pq.read_table(path).to_pandas()
        except (pa.ArrowException, OSError):
            continue
        frame = frame[~frame["run_id"].isin(seen)]
        seen.update(frame["run_id"].unique())
        frames.append(frame)
    if not frames:
        return pd.DataFrame(columns=["run_id", "i", "j", "start", "end", "start_step", "end_step"])
    logs = pd.concat(frames, ignore_index=True)
    return logs.sort_values(["run_id", "start_step", "i", "j"], kind="stable", ignore_index=True)


def load_contacts(directory: str | Path) -> pd.DataFrame:
    """The contact logs of a study run with ``contacts = true``, keyed by ``run_id``:
    ``contacts.parquet`` when the study completed, else the contact parts so far.

    Examples
    --------
    The ``link-loss`` study keeps contact logs (here the store that ``kinetrack reproduce
    --out report --quick --extended`` wrote):

    >>> from kinetrack.studies import load_contacts
    >>> log = load_contacts("report/store/link-loss-quick")
    >>> log.columns.tolist()
    ['i', 'j', 'start', 'end', 'start_step', 'end_step', 'run_id']
    """
    directory = Path(directory)
    load_results(directory)  # the same checks: a directory holding a study
    final = directory / CONTACTS_FILE
    if final.exists():
        try:
            return pq.read_table(final).to_pandas()
        except (pa.ArrowException, OSError):
            pass
    if not (directory / CONTACTS_DIR).is_dir():
        raise ConfigError(
            f"directory {str(directory)!r} holds no contact logs (run the study with "
            "contacts = true)",
            param="directory",
        )
    return read_contact_parts(directory)


def load_results(directory: str | Path, unreadable: list[Path] | None = None) -> pd.DataFrame:
    """The run table of a study directory (complete or not), one row per run.

    Reads ``results.parquet`` when the study completed (and it is readable), else the
    parts written so far; unreadable files are skipped and listed in ``unreadable``.

    Examples
    --------
    The store that ``kinetrack reproduce --out report --quick`` wrote for the coverage
    sweep (10 conditions x 3 protocols x 2 replicates):

    >>> from kinetrack.studies import load_results
    >>> runs = load_results("report/store/coverage-sweep-quick")
    >>> len(runs), {"run_id", "protocol", "coverage", "error", "aoi"} <= set(runs.columns)
    (60, True)
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise ConfigError(
            f"directory {str(directory)!r} does not exist or is not a directory",
            param="directory",
        )
    if not (directory / STUDY_FILE).exists():
        raise ConfigError(
            f"directory {str(directory)!r} holds no kinetrack study (no {STUDY_FILE})",
            param="directory",
        )
    final = directory / RESULTS_FILE
    if final.exists():
        try:
            return pq.read_table(final).to_pandas()
        except (pa.ArrowException, OSError):
            if unreadable is not None:
                unreadable.append(final)
    return read_parts(directory, unreadable)
