"""Condition means on a synthetic table with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kinetrack.analysis.tables import condition_means


def test_condition_means_known_answer():
    table = pd.DataFrame(
        {
            "condition": [0, 0, 0, 1, 1],
            "protocol": ["pairwise"] * 5,
            "n_robots": [10, 10, 10, 20, 20],
            "error": [0.1, 0.2, 0.3, 0.5, 0.7],
            "aoi": [1.0, 2.0, 3.0, 4.0, 4.0],
        }
    )
    means = condition_means(table)
    assert list(means["condition"]) == [0, 1]
    assert means["error"].tolist() == pytest.approx([0.2, 0.6])
    assert means["error_se"].tolist() == pytest.approx(
        [0.1 / np.sqrt(3), 0.1 * np.sqrt(2) / np.sqrt(2)]
    )
    assert means["aoi_se"].tolist()[1] == 0.0
    assert means["runs"].tolist() == [3, 2] and means["n_robots"].tolist() == [10, 20]
