"""Robot failures (docs/model.md section 14, "Robot failures"): what failing robots cost a
team, and how many spares buy the error back."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from kinetrack import theory

KEYS = ("n_robots", "failure_rate")


def failure_effect(runs: pd.DataFrame) -> pd.DataFrame:
    """Per team size and failure rate: mean and standard error over replicates of
    ``error``, ``aoi`` and ``alive_fraction``, beside the expected working share
    (``alive_expected``, :func:`kinetrack.theory.expected_alive_fraction`) and ``runs``.

    A run with no working robot in the window has no AoI; the AoI columns average the
    runs that have one (``aoi_runs``).
    """
    table = runs.assign(failure_rate=runs["failure_rate"].fillna(0.0))
    grouped = table.groupby(list(KEYS), sort=True)
    out = grouped[["dt", "duration", "steady_fraction"]].first()
    for metric in ("error", "aoi", "alive_fraction"):
        out[metric] = grouped[metric].mean()
        out[f"{metric}_se"] = grouped[metric].std(ddof=1) / np.sqrt(grouped[metric].count())
    out["aoi_runs"] = grouped["aoi"].count()
    out["runs"] = grouped.size()
    out = out.reset_index()
    expected = []
    for row in out.itertuples():
        steps = int(round(row.duration / row.dt))
        window = max(1, min(steps, math.ceil(row.steady_fraction * steps - 1e-9)))
        expected.append(
            float(theory.expected_alive_fraction(row.failure_rate, row.dt, steps, window))
        )
    out["alive_expected"] = expected
    return out.drop(columns=["dt", "duration", "steady_fraction"])


def spares_needed(effect: pd.DataFrame) -> pd.DataFrame:
    """For each failure-free team size ``n_robots`` and each failure rate above 0: the
    team size at that rate whose mean error equals the failure-free team's
    (``n_needed``, interpolated linearly in log N between the sizes measured, never
    beyond them; the smallest size where even that one reaches it), and ``spares =
    n_needed - n_robots`` rounded up to whole robots.
    ``n_needed`` is NaN (and ``beyond`` true) where no measured size at that rate
    reaches the error.

    ``effect`` is :func:`failure_effect`'s table (or any with ``n_robots``,
    ``failure_rate`` and ``error``).

    Examples
    --------
    A team whose error halves with every doubling, and failures that cost a doubling:

    >>> import pandas as pd
    >>> from kinetrack.analysis.failures import spares_needed
    >>> effect = pd.DataFrame({"n_robots": [10, 20, 40, 10, 20, 40],
    ...                        "failure_rate": [0, 0, 0, 0.01, 0.01, 0.01],
    ...                        "error": [0.4, 0.2, 0.1, 0.8, 0.4, 0.2]})
    >>> spares_needed(effect)[["n_robots", "n_needed", "spares"]].values.tolist()
    [[10.0, 20.0, 10.0], [20.0, 40.0, 20.0], [40.0, nan, nan]]
    """
    free = effect[effect["failure_rate"] == 0.0].set_index("n_robots")["error"].sort_index()
    rows = []
    for rate, part in effect[effect["failure_rate"] > 0.0].groupby("failure_rate", sort=True):
        part = part.sort_values("n_robots")
        sizes = part["n_robots"].to_numpy(float)
        errors = part["error"].to_numpy(float)
        for n_robots, target in free.items():
            needed = _crossing(sizes, errors, float(target))
            rows.append({
                "failure_rate": rate, "n_robots": float(n_robots), "error_free": float(target),
                "n_needed": needed, "spares": math.ceil(needed - n_robots - 1e-9)
                if math.isfinite(needed) else math.nan, "beyond": not math.isfinite(needed),
            })  # fmt: skip
    return pd.DataFrame(rows)


def _crossing(sizes: np.ndarray, errors: np.ndarray, target: float) -> float:
    """The first size at which ``errors`` (by increasing ``sizes``) falls to ``target``,
    linear in log size between the two measured sizes around it; NaN when none does."""
    if errors.size == 0 or not np.isfinite(errors).any():
        return math.nan
    if errors[0] <= target:  # already at the smallest size: at most that one
        return float(sizes[0])
    for a in range(sizes.size - 1):
        e0, e1 = errors[a], errors[a + 1]
        if e1 <= target < e0:
            share = (e0 - target) / (e0 - e1)
            log_n = math.log(sizes[a]) + share * (math.log(sizes[a + 1]) - math.log(sizes[a]))
            return float(math.exp(log_n))
    return math.nan
