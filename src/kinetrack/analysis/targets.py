"""Several targets (docs/model.md section 14): how a bandwidth limit couples targets
that would otherwise spread independently."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kinetrack.analysis.paired import paired_effect

UNLIMITED = 0  # the bandwidth label of runs without a limit


def with_bandwidth_label(runs: pd.DataFrame) -> pd.DataFrame:
    """A ``bandwidth_limit`` column: the run's ``bandwidth``, 0 where unlimited."""
    limit = runs["bandwidth"] if "bandwidth" in runs else pd.Series(np.nan, index=runs.index)
    return runs.assign(bandwidth_limit=limit.fillna(UNLIMITED).astype(int))


def bandwidth_coupling(
    runs: pd.DataFrame, limit: int = 1, n_boot: int = 1000, seed: int = 2026
) -> pd.DataFrame:
    """Error with ``bandwidth = limit`` minus error unlimited, per team size and K.

    Runs are paired by replicate (the study shares seeds across ``bandwidth``); see
    :func:`~kinetrack.analysis.paired.paired_effect` for the columns. With one target a
    limit of one estimate per step changes nothing, so the K = 1 row is a check (0).

    Examples
    --------
    >>> from kinetrack.analysis.targets import bandwidth_coupling
    >>> from kinetrack.studies import load_results
    >>> coupling = bandwidth_coupling(load_results("report/store/multi-target-quick"), n_boot=200)
    >>> coupling.loc[coupling["n_targets"] == 1, "difference"].tolist()
    [0.0, 0.0, 0.0]
    """
    return paired_effect(
        with_bandwidth_label(runs),
        "bandwidth_limit",
        UNLIMITED,
        limit,
        by=("n_robots", "n_targets"),
        n_boot=n_boot,
        seed=seed,
    )


def error_by_targets(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean error and its standard error per team size, bandwidth and K, with the slope
    of error against log2 K for each team size and bandwidth (``slope_per_doubling``)."""
    table = with_bandwidth_label(runs)
    keys = ["n_robots", "bandwidth_limit", "n_targets"]
    means = table.groupby(keys, sort=True)["error"].agg(["mean", "sem", "size"]).reset_index()
    means = means.rename(columns={"mean": "error", "sem": "error_se", "size": "runs"})
    slopes = {}
    for key, part in means.groupby(["n_robots", "bandwidth_limit"]):
        x = np.log2(part["n_targets"].to_numpy(float))
        slopes[key] = float(np.polyfit(x, part["error"], 1)[0]) if len(part) > 1 else np.nan
    means["slope_per_doubling"] = [
        slopes[(n, b)] for n, b in zip(means["n_robots"], means["bandwidth_limit"], strict=True)
    ]
    return means
