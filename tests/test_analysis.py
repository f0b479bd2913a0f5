"""Analyses on synthetic data with known answers."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from kinetrack import theory
from kinetrack.analysis import paper
from kinetrack.analysis.access import access_band, logistic_drop
from kinetrack.analysis.limits import encounter_check, geometry_limit, motion_robustness
from kinetrack.analysis.predictive import cross_validation, held_out_levels
from kinetrack.analysis.staleness import staleness_families


def test_access_band_recovers_a_known_logistic(seed):
    rng = np.random.default_rng(seed)
    coverage = 10 ** rng.uniform(-1.5, 1.0, 200)
    mid, slope = math.log10(0.4), 4.0
    error = logistic_drop(np.log10(coverage), 0.05, 0.9, slope, mid) + rng.normal(0, 0.01, 200)
    band = access_band(pd.DataFrame({"coverage": coverage, "error": error}), n_boot=200, seed=seed)
    assert band.midpoint == pytest.approx(0.4, rel=0.05)
    half = math.log(3) / slope
    assert band.band[0] == pytest.approx(10 ** (mid - half), rel=0.08)
    assert band.band[1] == pytest.approx(10 ** (mid + half), rel=0.08)
    lo, hi = band.interval
    assert lo <= band.midpoint <= hi
    width = hi - lo
    assert lo - width < 0.4 < hi + width  # a 95% interval may miss; never by much
    assert band.interval[1] - band.interval[0] < band.band[1] - band.band[0]
    other = access_band(
        pd.DataFrame({"coverage": coverage, "error": error}),
        quantiles=(0.1, 0.9),
        n_boot=20,
        seed=seed,
    )
    assert other.band[0] < band.band[0] and other.band[1] > band.band[1]
    shifted = access_band(
        pd.DataFrame({"coverage": coverage, "error": error}),
        midpoint_quantile=0.25,
        n_boot=20,
        seed=seed,
    )
    assert shifted.midpoint == pytest.approx(band.band[0], rel=1e-6)
    assert shifted.inflection == pytest.approx(band.midpoint, rel=1e-6)
    assert set(band.to_frame()["quantity"]) >= {"midpoint", "band_25_75", "bootstrap_95"}


@pytest.mark.parametrize("levels", [1, 2, 4])
def test_access_band_refuses_fewer_coverage_levels_than_it_fits(levels):
    """Four parameters from fewer than five Lambda values: the fit stayed at its start
    (slope 5, midpoint the median) and the band looked like an answer. Many conditions
    at few levels are no better."""
    from kinetrack.errors import ConfigError

    coverage = np.repeat(np.logspace(-1, 1, levels), 20)
    error = logistic_drop(np.log10(coverage), 0.05, 0.9, 4.0, math.log10(0.4))
    means = pd.DataFrame({"coverage": coverage, "error": error})
    with pytest.raises(ConfigError, match=f"5 or more coverage levels.*got {levels}"):
        access_band(means, n_boot=20)
    five = np.repeat(np.logspace(-1, 1, 5), 20)
    error = logistic_drop(np.log10(five), 0.05, 0.9, 4.0, math.log10(0.4))
    band = access_band(pd.DataFrame({"coverage": five, "error": error}), n_boot=20)
    assert band.inflection == pytest.approx(0.4, rel=1e-3)


def _grid_means(noise: float, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for n in (10, 20, 40, 80):
        for side in (50.0, 100.0, 150.0, 200.0):
            for rc in (5.0, 10.0, 15.0, 20.0):
                for vt in (0.5, 1.0, 2.0, 4.0):
                    lam = theory.coverage(n, rc, side)
                    x = vt * 20.0 / (side * math.sqrt(2)) * (1 + rng.uniform(0, 1))
                    ll = math.log10(lam)
                    err = 0.3 - 0.2 * ll + 0.05 * ll**2 + 0.4 * x - 0.1 * x * ll
                    rows.append(
                        dict(
                            n_robots=n,
                            arena_side=side,
                            comm_radius=rc,
                            target_speed=vt,
                            coverage=lam,
                            staleness=x,
                            error=err + rng.normal(0, noise),
                        )
                    )
    return pd.DataFrame(rows)


def test_predictive_validation_on_a_known_quadratic(seed):
    means = _grid_means(0.0, seed)
    cv = cross_validation(means, seed=seed).summary().set_index("feature_set")
    assert cv.loc["Lambda, X", "rmse"] < 0.01 and cv.loc["Lambda, X", "r2"] > 0.99
    assert cv.loc["Lambda", "rmse"] > 5 * cv.loc["Lambda, X", "rmse"]
    held = held_out_levels(means)
    assert held.folds.groupby("feature_set").size().tolist() == [16, 16, 16]
    assert held.summary().set_index("feature_set").loc["Lambda, X", "rmse"] < 0.03
    raw = cross_validation(means, seed=seed, log_coverage=False).summary()
    assert raw.set_index("feature_set").loc["Lambda, X", "rmse"] > cv.loc["Lambda, X", "rmse"]


def test_staleness_families_find_a_known_power_law(seed):
    rng = np.random.default_rng(seed)
    conditions = np.repeat(np.arange(60), 5)
    x = np.repeat(3.0 * rng.uniform(0.05, 1.0, 60) ** 2, 5) * rng.uniform(0.9, 1.1, 300)
    error = 0.05 + 0.5 * x**0.5 + rng.normal(0, 0.01, 300)
    runs = pd.DataFrame(
        {
            "staleness": x,
            "error": error,
            "condition": conditions,
            "coverage": np.repeat(rng.uniform(0.1, 3.0, 60), 5),
        }
    )
    fits = staleness_families(runs, n_boot=200, seed=seed)
    scores = fits.scores[fits.scores["subset"] == "all"].set_index("family")["cv_rmse"]
    assert scores["square-root"] == pytest.approx(0.01, rel=0.25)
    assert scores["linear"] > 2 * scores["square-root"]
    params = fits.curves["all"]["power law"]
    assert params[2] == pytest.approx(0.5, abs=0.08)
    gain = fits.gains.set_index("subset").loc["all"]
    assert gain["best"] in ("square-root", "power law")
    assert 0 < gain["lower"] <= gain["reduction"] <= gain["upper"]
    assert set(fits.to_frame().columns) == {"family", "all", "Lambda > 0.6"}


def test_motion_robustness_on_monotone_data():
    coverage = np.logspace(-1, 1, 30)
    means = pd.DataFrame({"coverage": coverage, "error": 1.0 / (1 + coverage)})
    result = motion_robustness(means, "test", n_boot=200)
    assert result.rho == pytest.approx(-1.0)
    assert result.upper == pytest.approx(-1.0)
    expected = [np.median(means["error"][i * 10 : (i + 1) * 10]) for i in range(3)]
    assert result.tertile_medians == pytest.approx(tuple(expected))


def test_encounter_check_and_gamma_formulas():
    means = pd.DataFrame(
        {
            "robot_speed": [2.0],
            "comm_radius": [10.0],
            "arena_side": [100.0],
            "coverage": [1.2566],
            "pair_encounter_rate": [0.00445],
            "aoi": [20.0],
        }
    )
    out = encounter_check(means).to_frame().iloc[0]
    lemma = 8 * 2 * 10 / (math.pi * 1e4)
    assert out["pair_rate_lemma"] == pytest.approx(lemma)
    assert out["pair_rate_predicted"] == pytest.approx(lemma * (1 - 0.4 / math.pi + 0.01 / math.pi))
    assert out["gamma"] == pytest.approx(20.0 / (math.pi**2 * 10 / (8 * 2 * 1.2566)))


def test_geometry_limit_gap():
    means = pd.DataFrame(
        {
            "protocol": ["none", "none"],
            "target_speed": [1.0, 8.0],
            "staleness": [0.1, 0.9],
            "error": [0.2, 0.35],
            "error_se": [0.0, 0.0],
        }
    )
    table = geometry_limit(means).to_frame()
    assert table["gap"].tolist() == pytest.approx(
        [theory.GEOMETRY_ERROR - 0.2, theory.GEOMETRY_ERROR - 0.35]
    )


def test_paper_comparison_flags_differences():
    table = paper.compare([("a", "RMSE", 0.10, 0.11), ("b", "RMSE", 0.10, 0.2)])
    assert table["agrees"].tolist() == [True, False]
    assert table["difference"].tolist() == pytest.approx([0.01, 0.1])
    assert "**no**" in paper.to_markdown(table)


def test_batched_logistic_fits_are_the_one_by_one_fits():
    """Known answer: resamples of a noisy logistic, fitted all at once and one by one
    (scipy's Levenberg-Marquardt from the same start), agree to the fits' tolerance; a
    resample with a missing mean cannot be fitted and says so."""
    from kinetrack.analysis.access import _fit, batch_refit, logistic_drop, refit

    rng = np.random.default_rng(7)
    x = np.linspace(-1.5, 1.0, 40)
    y = logistic_drop(x, 0.1, 0.9, 4.0, -0.3) + rng.normal(0, 0.02, x.size)
    full = _fit(x, y, exact=True)
    picks = rng.integers(0, x.size, (300, x.size))
    resampled = y[picks]
    resampled[0, 3] = np.nan
    fits, ok = batch_refit(x[picks], resampled, full)
    assert not ok[0] and ok[1:].all()
    one_by_one = np.array([refit(x[p], y[p], full) for p in picks[1:]])
    np.testing.assert_allclose(fits[1:, 3], one_by_one[:, 3], atol=1e-5)
    np.testing.assert_allclose(fits[1:, 2], one_by_one[:, 2], rtol=1e-4)
    assert abs(full[3] + 0.3) < 0.05 and abs(full[2] - 4.0) < 0.5  # the known curve


def test_rank_correlation_is_scipys_spearman_rho_to_the_bit():
    from scipy.stats import spearmanr

    from kinetrack.analysis.limits import rank_correlation

    rng = np.random.default_rng(5)
    for _ in range(20):
        x = rng.integers(0, 8, 30).astype(float)  # ties
        y = -x + rng.normal(0, 2, 30)
        assert rank_correlation(x, y) == spearmanr(x, y).statistic
    assert np.isnan(rank_correlation(np.ones(5), np.arange(5.0)))  # no spread
    assert np.isnan(rank_correlation(np.array([1.0, np.nan, 2.0]), np.arange(3.0)))


def test_motion_robustness_loads_no_scipy_stats():
    """scipy.stats costs half a second to import; a worker that only ranks needs none."""
    code = (
        "import sys, numpy as np, pandas as pd\n"
        "from kinetrack.analysis.limits import motion_robustness\n"
        "rng = np.random.default_rng(0)\n"
        "cov = rng.uniform(0.1, 1, 40)\n"
        "means = pd.DataFrame({'coverage': cov, 'error': 1 - cov + rng.normal(0, .1, 40)})\n"
        "r = motion_robustness(means, 'crw', n_boot=50)\n"
        "print(r.rho < 0, 'scipy.stats' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True", "False"]


def test_batched_rank_correlations_are_spearmans_rho():
    from scipy.stats import spearmanr

    from kinetrack.analysis.limits import rank_correlations

    rng = np.random.default_rng(3)
    x = rng.integers(0, 6, (50, 20)).astype(float)  # ties, as resamples have
    y = x * -0.5 + rng.normal(0, 1, (50, 20))
    x[0] = 1.0  # no spread: undefined
    got = rank_correlations(x, y)
    assert np.isnan(got[0])
    want = [spearmanr(a, b).statistic for a, b in zip(x[1:], y[1:], strict=True)]
    np.testing.assert_allclose(got[1:], want, rtol=1e-12, atol=1e-14)
