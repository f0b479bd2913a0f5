"""Contact logs: the analyses on synthetic logs with known answers, and studies that store
the logs beside their run table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from kinetrack import ConfigError
from kinetrack.analysis.contacts import (
    contact_durations,
    contact_summary,
    exponential_tail,
    inter_contact_times,
)
from kinetrack.studies.catalog import get_study
from kinetrack.studies.runner import run_study
from kinetrack.studies.spec import make_study
from kinetrack.studies.store import load_contacts

LOG = pd.DataFrame(
    {
        "run_id": ["r0"] * 4 + ["r1"],
        "i": [0, 0, 0, 1, 0],
        "j": [1, 1, 1, 2, 1],
        "start": [0.0, 10.0, 30.0, 5.0, 2.0],
        "end": [2.0, 12.0, np.nan, 9.0, 4.0],
    }
)


def test_durations_leave_out_open_contacts():
    durations = contact_durations(LOG)
    assert durations["duration"].tolist() == [2.0, 2.0, 4.0, 2.0]


def test_inter_contact_times_by_pair_and_run():
    gaps = inter_contact_times(LOG, "gap")
    assert sorted(gaps["time"]) == [8.0, 18.0]  # pair (0, 1) in r0: 2 -> 10, 12 -> 30
    onsets = inter_contact_times(LOG, "onset")
    assert sorted(onsets["time"]) == [10.0, 20.0]
    with pytest.raises(ConfigError, match="kind must be one of"):
        inter_contact_times(LOG, "gaps")


def test_summary_per_run():
    table = contact_summary(LOG).set_index("run_id")
    assert table.loc["r0", "contacts"] == 4 and table.loc["r1", "contacts"] == 1
    assert table.loc["r0", "mean_duration"] == pytest.approx(8 / 3)
    assert table.loc["r0", "mean_gap"] == pytest.approx(13.0)
    assert np.isnan(table.loc["r1", "mean_gap"])


def test_exponential_tail_recognises_an_exponential(seed):
    rng = np.random.default_rng(seed)
    times = rng.exponential(40.0, 4000)
    fit = exponential_tail(times, quantile=0.5)
    assert fit["rate"] == pytest.approx(1 / 40.0, rel=0.1)
    assert fit["p_value"] > 1e-3
    uniform = rng.uniform(0, 100.0, 4000)  # bounded: its tail is not exponential
    assert exponential_tail(uniform)["p_value"] < 1e-6
    with pytest.raises(ConfigError, match="quantile must be"):
        exponential_tail(times, quantile=1.0)


def test_a_study_stores_contact_logs_keyed_by_run(tmp_path, seed):
    study = make_study(
        {
            "name": "logged",
            "seed": seed,
            "replicates": 2,
            "protocols": ["pairwise", "none"],
            "contacts": True,
            "base": {"duration": 30.0},
            "grid": {"n_robots": [10, 25]},
        }
    )
    runs = run_study(study, tmp_path / "store", workers=1, progress=False)
    logs = load_contacts(tmp_path / "store")
    assert set(logs["run_id"]) <= set(runs["run_id"]) and logs["run_id"].nunique() == len(runs)
    # per run: the contacts starting inside the window are the run's onsets
    window_first = runs.set_index("run_id")
    for run_id, log in logs.groupby("run_id"):
        row = window_first.loc[run_id]
        first = int(round(row["duration"] / row["dt"])) // 2 + 1
        assert (log["start_step"] >= first).sum() == row["onsets"]
    # protocols share trajectories, so they share contacts
    a = logs[logs.run_id == "0/pairwise/0"].drop(columns="run_id").reset_index(drop=True)
    b = logs[logs.run_id == "0/none/0"].drop(columns="run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    # resuming a finished study recomputes nothing and keeps the logs
    again = run_study(study, tmp_path / "store", workers=1, progress=False)
    pd.testing.assert_frame_equal(again, runs)
    pd.testing.assert_frame_equal(load_contacts(tmp_path / "store"), logs)


def test_contacts_must_be_a_boolean_and_off_leaves_fingerprints_alone():
    with pytest.raises(ConfigError, match="contacts"):
        make_study({"name": "x", "contacts": "yes"})
    assert "contacts" not in get_study("factorial").canonical()
    on = make_study({"name": "x", "contacts": True})
    assert on.canonical()["contacts"] is True
    assert on.fingerprint() != make_study({"name": "x"}).fingerprint()


def test_a_store_without_logs_says_so(tmp_path, seed):
    study = make_study({"name": "plain", "seed": seed, "replicates": 1, "base": {"duration": 5.0}})
    run_study(study, tmp_path / "store", workers=1, progress=False)
    with pytest.raises(ConfigError, match="holds no contact logs"):
        load_contacts(tmp_path / "store")
