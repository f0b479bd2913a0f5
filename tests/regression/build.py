"""Write the regression fixture: today's numbers for a slice of every bundled study and
every model option. Run only to re-baseline, on purpose:

    python tests/regression/build.py

The fixture guards every later change: with new options at their defaults, these numbers
must stay the same bit for bit (tests/test_regression.py).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).parent

# (study, replicate override): replicate r of condition i always draws from
# SeedSequence(seed, spawn_key=(i, r)), so a slice equals the full study's first replicates.
CASES = (
    ("geometry", 2),
    ("factorial", 1),
    ("factorial-lawnmower", 1),
    ("coverage-sweep", 1),
    ("base-sweeps", 1),
    (str(HERE / "variants.toml"), None),
)


def fixture_name(study: str) -> str:
    return Path(study).stem if study.endswith(".toml") else study


def compute(study: str, replicates: int | None, out: Path):
    from kinetrack.studies.runner import run_study

    return run_study(study, out, workers=1, replicates=replicates, progress=False)


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        for study, replicates in CASES:
            table = compute(study, replicates, Path(tmp) / fixture_name(study))
            table = table.drop(columns=["kinetrack_version"])
            path = HERE / f"{fixture_name(study)}.parquet"
            table.to_parquet(path, index=False)
            print(f"{path.name}: {len(table)} runs", file=sys.stderr)
