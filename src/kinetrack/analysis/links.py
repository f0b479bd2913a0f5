"""Link loss (docs/model.md section 14, "Lossy links"): how per-step link success ``p``
thins encounters, predicted from contact durations and checked against the runs.

A contact that keeps a pair in range for ``d`` steps exchanges at least once with
probability ``1 - (1 - p)^d``. The effective encounter rate, lambda_eff, is the
geometric rate lambda times the mean of that probability over contacts. Its measured
counterpart counts the contacts whose link did succeed, from the run's own link draws.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from kinetrack.random import link_key


def delivery_probability(steps_in_range, link_success: float) -> np.ndarray:
    """``1 - (1 - p)^d``: chance that a contact of ``d`` steps exchanges at least once."""
    steps = np.asarray(steps_in_range, dtype=float)
    return -np.expm1(steps * np.log1p(-link_success)) if link_success < 1 else np.ones_like(steps)


def _window(run: pd.Series) -> tuple[int, int, float]:
    """First window step, last step, window length [s] of a run record."""
    n_steps = int(round(run["duration"] / run["dt"]))
    window = max(1, min(n_steps, math.ceil(run["steady_fraction"] * n_steps - 1e-9)))
    return n_steps - window + 1, n_steps, window * run["dt"]


def effective_encounters(runs: pd.DataFrame, contacts: pd.DataFrame) -> pd.DataFrame:
    """Per run: geometric, predicted effective and measured effective encounter rates.

    Parameters
    ----------
    runs : run records with ``run_id``, ``seed``, ``condition`` (``seed_condition`` when
        the study shares seeds), ``replicate``, ``n_robots``, ``link_success``,
        ``duration``, ``dt``, ``steady_fraction``
    contacts : the study's contact table (``run_id``, ``i``, ``j``, ``start_step``,
        ``end_step``; -1 for a contact open at the end)

    Returns
    -------
    One row per run: ``run_id``, ``window_contacts``, ``rate_geometric``,
    ``rate_predicted`` and ``rate_measured`` [1/s per robot, as ``encounter_rate``],
    and ``delivered_fraction_predicted`` / ``_measured``.
    """
    from kinetrack.models.exchange import contacts_delivered  # compiled: loaded when used

    by_run = dict(tuple(contacts.groupby("run_id", sort=False)))
    rows = []
    for _, run in runs.iterrows():
        first, last, seconds = _window(run)
        log = by_run.get(run["run_id"], contacts.iloc[:0])
        log = log[log["start_step"] >= first]
        ends = log["end_step"].to_numpy(np.int64)
        last_in_range = np.where(ends < 0, last, ends - 1)
        steps = last_in_range - log["start_step"].to_numpy(np.int64) + 1
        p = float(run["link_success"])
        seeds = run.get("seed_condition", run["condition"])
        key = link_key(run["seed"], seeds, run["replicate"])
        delivered = contacts_delivered(key, log["i"], log["j"], log["start_step"], last_in_range, p)
        scale = 2.0 / (run["n_robots"] * seconds)
        predicted = delivery_probability(steps, p)
        rows.append(
            {
                "run_id": run["run_id"],
                "window_contacts": len(log),
                "rate_geometric": scale * len(log),
                "rate_predicted": scale * predicted.sum(),
                "rate_measured": scale * delivered.sum(),
                "delivered_fraction_predicted": predicted.mean() if len(log) else math.nan,
                "delivered_fraction_measured": delivered.mean() if len(log) else math.nan,
            }
        )
    return pd.DataFrame(rows)


def link_loss_check(
    runs: pd.DataFrame, contacts: pd.DataFrame, by: str = "n_robots"
) -> pd.DataFrame:
    """Per condition (``by`` x ``link_success``): the effective rate predicted from the
    contact durations against the measured one, and the AoI that the thinned rate
    predicts against the measured AoI.

    The AoI prediction scales the condition's AoI at ``p = 1`` by ``lambda / lambda_eff``
    (age grows as the inverse of the rate of useful encounters), which holds while the
    AoI is short against the window; sparse teams saturate below it.

    Examples
    --------
    >>> from kinetrack.analysis.links import link_loss_check
    >>> from kinetrack.studies import load_contacts, load_results
    >>> store = "report/store/link-loss-quick"
    >>> check = link_loss_check(load_results(store), load_contacts(store))
    >>> len(check), {"rate_predicted", "rate_measured", "aoi_predicted"} <= set(check.columns)
    (25, True)
    """
    rates = effective_encounters(runs, contacts)
    table = runs[["run_id", by, "link_success", "aoi", "encounter_rate"]].merge(rates, on="run_id")
    means = table.groupby([by, "link_success"], sort=True).agg(
        runs=("run_id", "size"),
        encounter_rate=("encounter_rate", "mean"),
        rate_geometric=("rate_geometric", "mean"),
        rate_predicted=("rate_predicted", "mean"),
        rate_measured=("rate_measured", "mean"),
        rate_measured_se=("rate_measured", "sem"),
        aoi=("aoi", "mean"),
        aoi_se=("aoi", "sem"),
    )
    means = means.reset_index()
    full = means[means["link_success"] == 1.0].set_index(by)
    base_aoi = means[by].map(full["aoi"])
    base_rate = means[by].map(full["rate_predicted"])
    means["aoi_predicted"] = base_aoi * base_rate / means["rate_predicted"]
    means["rate_ratio"] = means["rate_measured"] / means["rate_predicted"]
    means["aoi_ratio"] = means["aoi"] / means["aoi_predicted"]
    return means
