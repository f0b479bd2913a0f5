"""Which of the paper's conclusions hold under another reading of its open choices
(the prior of robots that have not met the target; pairwise against flood exchange).

Each verb takes run tables of the factorial (and of its lawnmower twin) run under one
reading and returns one tidy row per conclusion: what the paper found, what this
reading gives, and whether the conclusion ``holds``.
"""

from __future__ import annotations

import pandas as pd

from kinetrack.analysis import paper
from kinetrack.analysis.access import access_band
from kinetrack.analysis.limits import motion_robustness
from kinetrack.analysis.predictive import cross_validation, held_out_levels
from kinetrack.analysis.staleness import staleness_families, subset_kind
from kinetrack.analysis.tables import condition_means

STALENESS_RESAMPLES = 20  # the staleness fits' bootstrap, whose interval no conclusion uses


def _ordering(scores: dict[str, float]) -> str:
    """Feature sets from worst to best R^2, e.g. ``X < Lambda < Lambda, X``."""
    return " < ".join(sorted(scores, key=scores.get))


COLUMNS = ["conclusion", "paper", "ours", "holds"]


def conclusions(
    factorial: pd.DataFrame,
    lawnmower: pd.DataFrame | None = None,
    *,
    coverage_threshold: float = paper.CONNECTED_THRESHOLD,
    n_boot: int = 1000,
    seed: int = 2026,
) -> pd.DataFrame:
    """The paper's conclusions checked on one reading's runs.

    Rows (``conclusion``, ``paper``, ``ours``, ``holds``):

    - Table 1 and Table 2 orderings: feature sets ranked by R^2 as the paper ranks them;
    - access band: the fitted inflection lies inside the paper's band [0.226, 0.597];
    - best staleness family, all conditions and connected subset: the paper's best
      family is ours too (the families differ by a few thousandths in RMSE);
    - lawnmower correlation (with ``lawnmower``): the Spearman rho of log Lambda and
      error is negative (its 95% interval below 0) and at least as strong as the upper
      end of the paper's interval (-0.576): coverage still orders error under
      structured motion.

    The factorial's rows (:func:`factorial_conclusions`) and the lawnmower's
    (:func:`lawnmower_conclusion`) are independent of each other: a report computes each
    as soon as its study is complete.
    """
    rows = factorial_conclusions(
        factorial, coverage_threshold=coverage_threshold, n_boot=n_boot, seed=seed
    )
    return with_lawnmower(rows, lawnmower, n_boot=n_boot, seed=seed)


def with_lawnmower(
    rows: pd.DataFrame, lawnmower: pd.DataFrame | None, *, n_boot: int = 1000, seed: int = 2026
) -> pd.DataFrame:
    """A reading's factorial ``rows`` (:func:`factorial_conclusions`), then its lawnmower
    twin's row when the twin's runs are given: the table :func:`conclusions` returns."""
    if lawnmower is None:
        return rows
    twin = lawnmower_conclusion(lawnmower, n_boot=n_boot, seed=seed)
    return pd.concat([rows, twin], ignore_index=True)


def factorial_conclusions(
    factorial: pd.DataFrame,
    *,
    coverage_threshold: float = paper.CONNECTED_THRESHOLD,
    n_boot: int = 1000,
    seed: int = 2026,
) -> pd.DataFrame:
    """The rows of :func:`conclusions` that the factorial's runs decide: the orderings of
    Tables 1 and 2, the access band and the best staleness families."""
    means = condition_means(factorial)
    rows = []
    for label, validation, published in (
        ("Table 1 ordering (5-fold CV R^2)", cross_validation(means, seed=seed), paper.TABLE1),
        ("Table 2 ordering (held-out R^2)", held_out_levels(means), paper.TABLE2),
    ):
        summary = validation.summary().set_index("feature_set")["r2"]
        ours = _ordering(summary.to_dict())
        theirs = _ordering({k: v[2] for k, v in published.items()})
        rows.append((label, theirs, ours, ours == theirs))
    band = access_band(means, n_boot=n_boot, seed=seed, exact=True)
    low, high = paper.ACCESS_BAND["lower"], paper.ACCESS_BAND["upper"]
    rows.append(
        (
            "access band: inflection inside the paper's band",
            f"{paper.ACCESS_BAND['midpoint']:.3f} in [{low}, {high}]",
            f"{band.midpoint:.3f} (95% [{band.interval[0]:.3f}, {band.interval[1]:.3f}])",
            bool(low <= band.midpoint <= high),
        )
    )
    fits = staleness_families(  # only the best family is read: its gain's interval is not
        factorial, coverage_threshold=coverage_threshold, n_boot=STALENESS_RESAMPLES, seed=seed
    )
    for _, gain in fits.gains.iterrows():
        kind = subset_kind(gain["subset"])
        best = paper.STALENESS_GAIN[kind][0]
        rows.append(
            (
                f"best staleness family ({gain['subset']})",
                best,
                f"{gain['best']} (gain over linear {gain['reduction']:.4f})",
                gain["best"] == best,
            )
        )
    return pd.DataFrame(rows, columns=COLUMNS)


def lawnmower_conclusion(
    lawnmower: pd.DataFrame, *, n_boot: int = 1000, seed: int = 2026
) -> pd.DataFrame:
    """The row of :func:`conclusions` that the lawnmower twin's runs decide: error falls
    with Lambda under structured motion."""
    motion = motion_robustness(condition_means(lawnmower), "lawnmower", n_boot, seed=seed)
    row = (
        "lawnmower: error falls with Lambda (Spearman rho)",
        f"{paper.MOTION['rho']:.3f} [{paper.MOTION['rho_lower']:.3f}, "
        f"{paper.MOTION['rho_upper']:.3f}]",
        f"{motion.rho:.3f} [{motion.lower:.3f}, {motion.upper:.3f}]",
        bool(motion.upper < 0 and motion.rho <= paper.MOTION["rho_upper"]),
    )
    return pd.DataFrame([row], columns=COLUMNS)


def conclusions_by_reading(
    factorials: dict[str, pd.DataFrame],
    lawnmowers: dict[str, pd.DataFrame] | None = None,
    **options,
) -> pd.DataFrame:
    """:func:`conclusions` for every reading, stacked with a ``reading`` column."""
    lawnmowers = lawnmowers or {}
    return stack_readings(
        {
            name: conclusions(runs, lawnmowers.get(name), **options)
            for name, runs in factorials.items()
        }
    )


def stack_readings(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The :func:`conclusions` of each reading (name -> table), stacked in that order with
    a ``reading`` column."""
    frames = [table.assign(reading=name) for name, table in tables.items()]
    table = pd.concat(frames, ignore_index=True)
    return table[["reading", "conclusion", "paper", "ours", "holds"]]
