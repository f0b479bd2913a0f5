"""Paired comparisons on common seeds: a treatment against a control, run on the same
draws (a study's ``common_seeds``), with bootstrap intervals over replicates."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd


def paired_effect(
    runs: pd.DataFrame,
    field: str,
    control,
    treatment,
    by: Sequence[str],
    metric: str = "error",
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 2026,
) -> pd.DataFrame:
    """Treatment minus control of ``metric``, per group of ``by``, paired by replicate.

    Runs on common seeds share their draws: the same starts, headings and target path.
    For ``rendezvous`` robots that is all they share: they move by what they know, so
    when ``field`` changes what they know (the motion, protocol, link success or prior),
    their paths part after the first exchange, and a pair compares two teams that
    started alike, not one team moved two ways.

    Parameters
    ----------
    runs : run table with ``field``, ``by``, ``replicate`` and ``metric``
    field, control, treatment : the column that differs and its two values
    by : the columns that define a comparison (e.g. ``n_robots``, ``target_speed``)

    Returns
    -------
    One row per group: ``by``, ``control``/``treatment`` means, ``difference`` (mean of
    the paired differences), its bootstrap ``lower``/``upper``, ``relative`` (difference
    over the control mean), ``pairs`` and ``significant`` (the interval excludes 0).

    Examples
    --------
    Rendezvous robots against random walkers on common seeds:

    >>> from kinetrack.analysis.paired import paired_effect
    >>> from kinetrack.studies import load_results
    >>> runs = load_results("report/store/rendezvous-quick")
    >>> effects = paired_effect(runs, "robot_motion", "crw", "rendezvous",
    ...                         by=("target_speed", "n_robots"), n_boot=200)
    >>> effects.columns.tolist()[2:6], len(effects)
    (['control', 'treatment', 'difference', 'lower'], 10)
    """
    keys = [*by, "replicate"]
    a = runs.loc[runs[field] == control, [*keys, metric]]
    b = runs.loc[runs[field] == treatment, [*keys, metric]]
    both = a.merge(b, on=keys, suffixes=("_control", "_treatment"))
    both["diff"] = both[f"{metric}_treatment"] - both[f"{metric}_control"]
    rng = np.random.default_rng(seed)
    tail = (1 - level) / 2
    rows = []
    for values, part in both.groupby(list(by), sort=True):
        diff = part["diff"].to_numpy(float)
        boots = rng.choice(diff, (n_boot, len(diff))).mean(axis=1)
        lower, upper = np.quantile(boots, [tail, 1 - tail])
        control_mean = float(part[f"{metric}_control"].mean())
        rows.append(
            {
                **dict(zip(by, values if isinstance(values, tuple) else (values,), strict=True)),
                "control": control_mean,
                "treatment": float(part[f"{metric}_treatment"].mean()),
                "difference": float(diff.mean()),
                "lower": float(lower),
                "upper": float(upper),
                "relative": float(diff.mean() / control_mean) if control_mean else np.nan,
                "pairs": len(diff),
                "significant": bool(lower > 0 or upper < 0),
            }
        )
    return pd.DataFrame(rows)


def helpful_range(effects: pd.DataFrame, over: str, by: Sequence[str] = ()) -> pd.DataFrame:
    """Where the treatment significantly lowers the metric: per group of ``by``, the
    smallest and largest ``over`` with an interval entirely below 0, the number of such
    levels, and the largest reduction (most negative ``difference``) with its interval.

    Examples
    --------
    >>> from kinetrack.analysis.paired import helpful_range, paired_effect
    >>> from kinetrack.studies import load_results
    >>> runs = load_results("report/store/rendezvous-quick")
    >>> effects = paired_effect(runs, "robot_motion", "crw", "rendezvous",
    ...                         by=("target_speed", "coverage"), n_boot=200)
    >>> helpful_range(effects, "coverage", by=("target_speed",))["target_speed"].tolist()
    [1.0, 4.0]
    """
    groups = effects.groupby(list(by), sort=True) if by else [((), effects)]
    rows = []
    for values, part in groups:
        good = part[part["upper"] < 0]
        best = part.loc[part["difference"].idxmin()]
        row = dict(zip(by, values if isinstance(values, tuple) else (values,), strict=True))
        rows.append(
            {
                **row,
                f"{over}_low": float(good[over].min()) if len(good) else np.nan,
                f"{over}_high": float(good[over].max()) if len(good) else np.nan,
                "levels_lowered": len(good),
                "levels": len(part),
                f"best_{over}": float(best[over]),
                "best_difference": float(best["difference"]),
                "best_lower": float(best["lower"]),
                "best_upper": float(best["upper"]),
                "best_relative": float(best["relative"]),
            }
        )
    return pd.DataFrame(rows)
