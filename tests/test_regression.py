"""Today's numbers, value for value: a slice of every bundled study and every model option.

The fixture (``tests/regression/*.parquet``) was written by ``tests/regression/build.py``
before any refactoring; with new options at their defaults, every number must stay the
same bit for bit. Re-baseline only on purpose, by running that script.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent / "regression"))
from build import CASES, HERE, compute, fixture_name  # noqa: E402


@pytest.mark.parametrize(("study", "replicates"), CASES, ids=[fixture_name(s) for s, _ in CASES])
def test_numbers_equal_the_fixture(study, replicates, tmp_path):
    expected = pd.read_parquet(HERE / f"{fixture_name(study)}.parquet")
    got = compute(study, replicates, tmp_path / "store")
    missing = sorted(set(expected.columns) - set(got.columns))
    assert not missing, f"columns gone: {missing}"
    got = got.set_index("run_id").loc[expected["run_id"]].reset_index()
    for column in expected.columns:
        want, have = expected[column].to_numpy(), got[column].to_numpy()
        if want.dtype.kind == "f":
            same = (want == have) | (np.isnan(want) & np.isnan(have.astype(float)))
        else:
            same = want == have
        bad = np.flatnonzero(~same)
        assert bad.size == 0, (
            f"{column}: {bad.size} of {len(want)} runs changed, first "
            f"{expected['run_id'].iloc[bad[0]]}: {want[bad[0]]!r} -> {have[bad[0]]!r}"
        )
