"""The results store: a directory of Parquet parts beside the study definition.

Layout of ``DIR``::

    study.json            the study definition (canonical JSON) and its fingerprint
    parts/part-NNNNNN.parquet   one row per finished run, written in batches
    results.parquet       every run, sorted; written when the study completes

Every file is written to a temporary name in the same directory and then renamed, so a
killed process never leaves a file that reads as complete but is not; leftovers named
``*.tmp`` are ignored and removed. A run is identified by ``run_id =
"condition/protocol/replicate"``; resuming skips the ids already present in any part, and
reading drops any duplicate id, so no run is ever counted twice.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from kinetrack.config import ConfigError
from kinetrack.studies.spec import Study, make_study

STUDY_FILE = "study.json"
PARTS_DIR = "parts"
RESULTS_FILE = "results.parquet"
LOCK_FILE = ".lock"
SORT_KEYS = ["condition", "protocol", "replicate"]


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _atomic_write_table(path: Path, frame: pd.DataFrame) -> None:
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False), tmp)
    with open(tmp, "rb") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, path)


class ResultStore:
    """Resumable, append-only store of one study's run records in ``directory``."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.parts = self.directory / PARTS_DIR
        self._next_part = 0
        self._locked = False

    # ---- opening ----------------------------------------------------------------------
    def open(self, study: Study) -> set[str]:
        """Prepare the directory for ``study``; return the ids of runs already done.

        Refuses (``ConfigError``) a non-empty directory that holds another study or
        files that are not a kinetrack store. Nothing is overwritten.
        """
        d = self.directory
        if d.exists() and not d.is_dir():
            raise ConfigError(f"--out {str(d)!r} exists and is not a directory")
        saved = d / STUDY_FILE
        if d.exists() and any(d.iterdir()) and not saved.exists():
            raise ConfigError(
                f"--out {str(d)!r} is not empty and holds no kinetrack study; "
                "choose an empty or new directory"
            )
        if saved.exists():
            previous = self.saved_study()
            if previous.fingerprint() != study.fingerprint():
                raise ConfigError(
                    f"--out {str(d)!r} holds study {previous.name!r} with another definition "
                    f"({_differences(previous, study)}); use a new directory to run "
                    f"{study.name!r}, nothing was changed"
                )
        self.parts.mkdir(parents=True, exist_ok=True)
        self._lock()
        if not saved.exists():
            payload = {"fingerprint": study.fingerprint(), "study": study.canonical()}
            _atomic_write_bytes(saved, json.dumps(payload, indent=2).encode())
        for leftover in self.parts.glob("*.tmp"):
            leftover.unlink()
        existing = sorted(self.parts.glob("part-*.parquet"))
        if existing:
            self._next_part = int(existing[-1].stem.split("-")[1]) + 1
        return set(self.done_ids())

    def saved_study(self) -> Study:
        """The study definition saved in the directory."""
        payload = json.loads((self.directory / STUDY_FILE).read_text())
        return make_study(payload["study"], where=f"{self.directory / STUDY_FILE}: ")

    def _lock(self) -> None:
        path = self.directory / LOCK_FILE
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                pid = int(path.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _alive(pid) and pid != os.getpid():
                raise ConfigError(
                    f"--out {str(self.directory)!r} is in use by process {pid}; "
                    "wait for it or stop it"
                ) from None
            path.unlink(missing_ok=True)
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        self._locked = True

    def close(self) -> None:
        """Release the directory lock."""
        if self._locked:
            (self.directory / LOCK_FILE).unlink(missing_ok=True)
            self._locked = False

    # ---- writing ----------------------------------------------------------------------
    def write_batch(self, records: list[dict[str, Any]]) -> None:
        """Append finished runs as one new part file (atomic)."""
        if not records:
            return
        frame = pd.DataFrame(records)
        path = self.parts / f"part-{self._next_part:06d}.parquet"
        _atomic_write_table(path, frame)
        self._next_part += 1

    def finalize(self) -> pd.DataFrame:
        """Write ``results.parquet`` (every run, sorted) and return it."""
        frame = read_parts(self.directory)
        _atomic_write_table(self.directory / RESULTS_FILE, frame)
        return frame

    def done_ids(self) -> list[str]:
        """Run ids present in the parts."""
        ids: list[str] = []
        for path in sorted(self.parts.glob("part-*.parquet")):
            ids += pq.read_table(path, columns=["run_id"]).column("run_id").to_pylist()
        return ids


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _differences(old: Study, new: Study) -> str:
    a, b = old.canonical(), new.canonical()
    keys = [k for k in a if a.get(k) != b.get(k)]
    return "differs in " + ", ".join(keys) if keys else "differs"


def read_parts(directory: str | Path) -> pd.DataFrame:
    """Every run recorded in ``directory``'s parts, one row per run id, sorted."""
    parts = sorted((Path(directory) / PARTS_DIR).glob("part-*.parquet"))
    if not parts:
        return pd.DataFrame()
    frame = pd.concat([pq.read_table(p).to_pandas() for p in parts], ignore_index=True)
    frame = frame.drop_duplicates("run_id", keep="first")
    return frame.sort_values(SORT_KEYS, kind="stable").reset_index(drop=True)


def load_results(directory: str | Path) -> pd.DataFrame:
    """The run table of a study directory (complete or not), one row per run.

    Reads ``results.parquet`` when the study completed, else the parts written so far.
    """
    directory = Path(directory)
    if not (directory / STUDY_FILE).exists():
        raise ConfigError(f"{str(directory)!r} holds no kinetrack study (no {STUDY_FILE})")
    final = directory / RESULTS_FILE
    if final.exists():
        return pq.read_table(final).to_pandas()
    return read_parts(directory)
