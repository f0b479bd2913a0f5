"""Contact-log analyses (docs/model.md, "Contact log"): durations, inter-contact times and
whether their tail is exponential.

A contact log is a table with one row per contact: robots ``i < j``, ``start`` and ``end``
[s] (``end`` NaN while a contact lasts past the run), and, in a study's contact table,
``run_id``. Every verb takes such a table and returns a tidy table or a dict.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from kinetrack.errors import ConfigError

RUN_KEYS = ("run_id",)


def _runs(log: pd.DataFrame) -> list[str]:
    return [c for c in RUN_KEYS if c in log]


def contact_durations(log: pd.DataFrame) -> pd.DataFrame:
    """Completed contacts with their ``duration`` [s] (contacts open at the end of the run
    are left out: their length is unknown)."""
    done = log[log["end"].notna()].copy()
    done["duration"] = done["end"] - done["start"]
    return done


def inter_contact_times(log: pd.DataFrame, kind: str = "gap") -> pd.DataFrame:
    """Per pair (and run), the time between consecutive contacts [s].

    ``kind="gap"``: from the end of one contact to the start of the next (the delay-
    tolerant networking definition); ``kind="onset"``: from one start to the next, whose
    mean is the inverse of the pair's encounter rate. Returns ``i``, ``j``, the run key and
    ``time``.

    Examples
    --------
    >>> from kinetrack.analysis.contacts import inter_contact_times
    >>> from kinetrack.studies import load_contacts
    >>> log = load_contacts("report/store/contacts-quick")
    >>> inter_contact_times(log, kind="onset").columns.tolist()
    ['run_id', 'i', 'j', 'time']
    """
    if kind not in ("gap", "onset"):
        raise ConfigError(f"kind must be one of 'gap', 'onset' (got {kind!r})")
    keys = [*_runs(log), "i", "j"]
    ordered = log.sort_values([*keys, "start"])
    previous = ordered.groupby(keys)["end" if kind == "gap" else "start"].shift()
    times = ordered["start"] - previous
    out = ordered[keys].assign(time=times)
    return out[out["time"].notna()].reset_index(drop=True)


def contact_summary(log: pd.DataFrame) -> pd.DataFrame:
    """Per run: contacts, mean duration [s], mean inter-contact gap [s], mean
    onset-to-onset time [s].

    Examples
    --------
    >>> from kinetrack.analysis.contacts import contact_summary
    >>> from kinetrack.studies import load_contacts
    >>> summary = contact_summary(load_contacts("report/store/contacts-quick"))
    >>> summary.columns.tolist()
    ['run_id', 'contacts', 'mean_duration', 'mean_gap', 'mean_onset_interval']
    """
    keys = _runs(log) or None
    frames = {
        "contacts": log.assign(one=1),
        "duration": contact_durations(log),
        "gap": inter_contact_times(log, "gap"),
        "onset": inter_contact_times(log, "onset"),
    }
    columns = {"contacts": "one", "duration": "duration", "gap": "time", "onset": "time"}
    parts = {}
    for name, frame in frames.items():
        series = frame[columns[name]]
        if keys:
            parts[name] = series.groupby([frame[k] for k in keys]).agg(
                "sum" if name == "contacts" else "mean"
            )
        else:
            parts[name] = pd.Series([series.sum() if name == "contacts" else series.mean()])
    out = pd.DataFrame(
        {
            "contacts": parts["contacts"],
            "mean_duration": parts["duration"],
            "mean_gap": parts["gap"],
            "mean_onset_interval": parts["onset"],
        }
    )
    return out.reset_index() if keys else out


def exponential_tail(times, quantile: float = 0.5) -> dict[str, float]:
    """Fit an exponential to the tail of a sample of waiting times [s].

    Above the threshold ``x0`` (the ``quantile`` of the sample), an exponential tail means
    the excesses ``x - x0`` are exponential (memoryless) with rate ``1 / mean``. Returns
    ``threshold``, ``rate`` [1/s], ``n`` (tail size), and the Kolmogorov-Smirnov
    ``statistic`` and ``p_value`` of the excesses against that exponential (a small
    p-value: the tail is not exponential).

    Examples
    --------
    Exponential waiting times have an exponential tail at their own rate:

    >>> import numpy as np
    >>> from kinetrack.analysis.contacts import exponential_tail
    >>> times = np.random.default_rng(1).exponential(scale=20.0, size=4000)
    >>> tail = exponential_tail(times)
    >>> round(tail["rate"], 2), tail["p_value"] > 0.01
    (0.05, True)
    """
    if not 0.0 <= quantile < 1.0:
        raise ConfigError(f"quantile must be >= 0 and < 1 (got {quantile})")
    values = np.asarray(times, dtype=float)
    values = values[np.isfinite(values)]
    if values.size < 3:
        raise ConfigError(f"times must hold at least 3 finite values (got {values.size})")
    threshold = float(np.quantile(values, quantile))
    excess = values[values > threshold] - threshold
    if excess.size < 3:
        nan = math.nan
        return {
            "threshold": threshold,
            "rate": nan,
            "n": int(excess.size),
            "statistic": nan,
            "p_value": nan,
        }
    scale = float(excess.mean())
    from scipy import stats  # a third of a second to import: only where used

    test = stats.kstest(excess, "expon", args=(0.0, scale))
    return {
        "threshold": threshold,
        "rate": 1.0 / scale,
        "n": int(excess.size),
        "statistic": float(test.statistic),
        "p_value": float(test.pvalue),
    }


def contact_rate_check(
    runs: pd.DataFrame, log: pd.DataFrame, by: str = "n_robots", quantile: float = 0.5
) -> pd.DataFrame:
    """Per condition (``by``): contact statistics pooled over its runs against the lemma.

    ``mean_onset_interval`` (pairs' onset-to-onset time [s]) beside ``lemma_interval``,
    the inverse of the finite-box pair rate ``2 r_c v_rel / A`` (homogeneous teams), and
    their ratio; ``mean_duration`` and ``mean_gap`` [s]; the exponential-tail fit of the
    gaps (:func:`exponential_tail`) with its ``tail_rate`` against the lemma's pair rate.
    Onset intervals longer than a run cannot be seen, so the measured mean is biased low
    by about the share of a run a pair waits; runs many times the interval keep it small.
    """
    from kinetrack import theory

    keyed = log.merge(runs[["run_id", by]], on="run_id")
    rows = []
    for value, part in keyed.groupby(by, sort=True):
        first = runs[runs[by] == value].iloc[0]
        rate = float(
            theory.pair_encounter_rate(
                first["robot_speed"], first["comm_radius"], first["arena_side"]
            )
        )
        onsets = inter_contact_times(part, "onset")["time"]
        gaps = inter_contact_times(part, "gap")["time"]
        tail = exponential_tail(gaps, quantile) if len(gaps) >= 3 else {}
        rows.append(
            {
                by: value,
                "runs": int(part["run_id"].nunique()),
                "contacts": len(part),
                "mean_duration": float(contact_durations(part)["duration"].mean()),
                "mean_gap": float(gaps.mean()),
                "mean_onset_interval": float(onsets.mean()),
                "lemma_interval": 1.0 / rate,
                "interval_ratio": float(onsets.mean() * rate),
                "tail_rate": tail.get("rate", math.nan),
                "tail_rate_ratio": tail.get("rate", math.nan) / rate,
                "tail_p_value": tail.get("p_value", math.nan),
                "tail_n": tail.get("n", 0),
            }
        )
    return pd.DataFrame(rows)


def gap_survival(
    runs: pd.DataFrame, log: pd.DataFrame, by: str = "n_robots", points: int = 60
) -> pd.DataFrame:
    """Empirical survival ``P(gap > t)`` of inter-contact gaps per condition (``by``), on
    ``points`` times from 0 to the 99th percentile: tidy ``by``, ``time`` [s],
    ``survival``. An exponential tail is a straight line on a log scale."""
    keyed = log.merge(runs[["run_id", by]], on="run_id")
    rows = []
    for value, part in keyed.groupby(by, sort=True):
        gaps = np.sort(inter_contact_times(part, "gap")["time"].to_numpy(float))
        if gaps.size == 0:
            continue
        times = np.linspace(0.0, float(np.quantile(gaps, 0.99)), points)
        survival = 1.0 - np.searchsorted(gaps, times, side="right") / gaps.size
        rows.append(pd.DataFrame({by: value, "time": times, "survival": survival}))
    return (
        pd.concat(rows, ignore_index=True)
        if rows
        else pd.DataFrame(columns=[by, "time", "survival"])
    )
