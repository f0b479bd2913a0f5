"""The analyses' options, validated when made (as :class:`~kinetrack.config.Scenario` and
:class:`~kinetrack.studies.spec.Study` are), so that a bad option is refused before any
study runs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from kinetrack.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

MIN_CONDITIONS = 5  # a subset needs this many conditions for its grouped 5-fold CV


@dataclass(frozen=True)
class AnalysisOptions:
    """The analyses' options (docs/model.md section 11): access-band quantiles, Lambda as
    log10 (default) or raw in the predictive models, the connected-regime threshold of
    the staleness fits, bootstrap resamples and the seed of folds and resamples.

    Checked when made, so that a bad option is refused before any study runs."""

    band_quantiles: tuple[float, float] = (0.25, 0.75)
    log_coverage: bool = True
    coverage_threshold: float = 0.60
    n_boot: int = 1000
    seed: int = 2026

    def __post_init__(self) -> None:
        low, high = self.band_quantiles
        if not 0 < low < high < 1:
            raise ConfigError(
                f"band quantiles must satisfy 0 < low < high < 1 (got {low:g}, {high:g})",
                param="band quantiles",
            )
        if not 0 < self.coverage_threshold < 1e6:
            raise ConfigError(
                f"coverage_threshold must be > 0 and < 1e6 (got {self.coverage_threshold:g})",
                param="coverage_threshold",
            )


def check_connected_threshold(conditions: pd.DataFrame, coverage_threshold: float) -> None:
    """Refuse a threshold that leaves fewer than ``MIN_CONDITIONS`` conditions above it.

    ``conditions`` has ``condition`` and ``coverage`` columns (runs or conditions).
    """
    above = conditions.loc[conditions["coverage"] > coverage_threshold, "condition"].nunique()
    if above < MIN_CONDITIONS:
        raise ConfigError(
            f"coverage_threshold must leave at least {MIN_CONDITIONS} conditions above it "
            f"(got {coverage_threshold:g}: {above} of {conditions['condition'].nunique()} "
            f"conditions have Lambda above it; the largest Lambda is "
            f"{conditions['coverage'].max():.3g})",
            param="coverage_threshold",
        )
