"""The paper's published numbers, and side-by-side comparison tables.

Nothing here feeds back into any computation: the numbers are only shown beside ours.
"""

from __future__ import annotations

import pandas as pd

TABLE1 = {  # 5-fold CV on factorial condition means: RMSE, MAE, R^2
    "X": (0.215, 0.167, 0.376),
    "Lambda": (0.139, 0.106, 0.739),
    "Lambda, X": (0.133, 0.096, 0.760),
}
TABLE2 = {  # held-out parameter levels
    "X": (0.235, 0.188, -0.215),
    "Lambda": (0.161, 0.128, 0.353),
    "Lambda, X": (0.155, 0.118, 0.438),
}
TABLE3 = {  # group-CV RMSE of staleness families: all conditions, Lambda > 0.60
    "linear": (0.257, 0.139),
    "square-root": (0.243, 0.132),
    "power law": (0.244, 0.132),
    "exponential saturation": (0.245, 0.131),
    "logistic": (0.253, 0.132),
    "piecewise linear": (0.246, 0.130),
}
ACCESS_BAND = {"midpoint": 0.367, "lower": 0.226, "upper": 0.597}
STALENESS_GAIN = {  # subset -> (best family, RMSE reduction over linear, 95% CI)
    "all": ("square-root", 0.0136, 0.0101, 0.0168),
    "connected": ("piecewise linear", 0.0089, 0.0056, 0.0120),
}
CONNECTED_THRESHOLD = 0.60  # the paper's connected subset is Lambda > 0.60
MOTION = {
    "rho": -0.734,
    "rho_lower": -0.842,
    "rho_upper": -0.576,
    "median_low": 0.262,
    "median_high": 0.059,
}
GEOMETRY_REFERENCE = 0.369

AGREEMENT_TOLERANCE = 0.02  # |ours - paper| up to this counts as agreeing (error units)


def compare(
    rows: list[tuple[str, str, float, float]], tolerance: float = AGREEMENT_TOLERANCE
) -> pd.DataFrame:
    """Side-by-side table from ``(row, column, paper, ours)`` tuples.

    Adds ``difference = ours - paper`` and ``agrees`` (``|difference| <= tolerance``).
    """
    out = pd.DataFrame(rows, columns=["row", "quantity", "paper", "ours"])
    out["difference"] = out["ours"] - out["paper"]
    out["agrees"] = out["difference"].abs() <= tolerance
    return out


def table1_comparison(summary: pd.DataFrame) -> pd.DataFrame:
    """Paper Table 1 against our CV summary (feature_set, rmse, mae, r2)."""
    return _metric_table(summary, TABLE1)


def table2_comparison(summary: pd.DataFrame) -> pd.DataFrame:
    """Paper Table 2 against our held-out-level summary."""
    return _metric_table(summary, TABLE2)


def _metric_table(summary: pd.DataFrame, paper: dict) -> pd.DataFrame:
    ours = summary.set_index("feature_set")
    rows = []
    for name, values in paper.items():
        for metric, published in zip(("rmse", "mae", "r2"), values, strict=True):
            rows.append(
                (
                    name,
                    metric.upper() if metric != "r2" else "R^2",
                    published,
                    float(ours.loc[name, metric]),
                )
            )
    return compare(rows)


def table3_comparison(scores: pd.DataFrame) -> pd.DataFrame:
    """Paper Table 3 against our family scores (subset, family, cv_rmse)."""
    subsets = list(dict.fromkeys(scores["subset"]))
    ours = scores.set_index(["subset", "family"])["cv_rmse"]
    rows = []
    for family, values in TABLE3.items():
        for subset, published in zip(subsets, values, strict=True):
            rows.append((family, subset, published, float(ours.loc[(subset, family)])))
    return compare(rows)


def to_markdown(table: pd.DataFrame, digits: int = 3) -> str:
    """A comparison table as GitHub Markdown (no extra dependency)."""
    header = "| " + " | ".join(table.columns) + " |"
    rule = "|" + "|".join("---" for _ in table.columns) + "|"
    lines = [header, rule]
    for _, row in table.iterrows():
        cells = []
        for value in row:
            if isinstance(value, bool) or hasattr(value, "dtype") and value.dtype == bool:
                cells.append("yes" if value else "**no**")
            elif isinstance(value, float):
                cells.append(f"{value:.{digits}f}")
            else:
                cells.append(str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
