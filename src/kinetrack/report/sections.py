"""Report sections: one function per study, each running that study's analyses and
adding its text, tables (with the paper's values beside ours) and figures. The pictures
come from :mod:`kinetrack.plots`; the files are written by :mod:`kinetrack.report.render`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from kinetrack import plots, theory
from kinetrack.analysis import paper
from kinetrack.analysis.access import access_band
from kinetrack.analysis.limits import encounter_check, geometry_limit, motion_robustness
from kinetrack.analysis.options import AnalysisOptions
from kinetrack.analysis.predictive import cross_validation, held_out_levels
from kinetrack.analysis.staleness import FAMILIES, staleness_families, subset_kind
from kinetrack.analysis.tables import SUMMARY_COLUMNS, condition_means
from kinetrack.report.render import (
    Report,
    Section,
    note_differences,
    save_figure,
    save_table,
)


def _means(runs: pd.DataFrame) -> pd.DataFrame:
    return condition_means(runs, by=("condition", "protocol"))


def access_section(
    report: Report, means: pd.DataFrame, opts: AnalysisOptions, partial: str | None
) -> None:
    """The access transition: logistic band, bootstrap interval, regime map."""
    import matplotlib.pyplot as plt

    band = access_band(means, quantiles=opts.band_quantiles, n_boot=opts.n_boot, seed=opts.seed)
    grid = np.logspace(np.log10(means["coverage"].min()), np.log10(means["coverage"].max()), 200)
    curve = pd.DataFrame({"coverage": grid, "error": band.predict(grid)})
    access = Section("Access limit: the transition band", partial=partial)
    access.text.append(
        f"A logistic in log10(Lambda) fitted to the {band.n_conditions} factorial condition "
        f"means has its inflection at Lambda = {band.midpoint:.3f} (95% bootstrap interval "
        f"[{band.interval[0]:.3f}, {band.interval[1]:.3f}]); the fitted drop is "
        f"{band.quantiles[0]:.0%} to {band.quantiles[1]:.0%} complete over "
        f"[{band.band[0]:.3f}, {band.band[1]:.3f}]. The paper reports the band "
        f"[{paper.ACCESS_BAND['lower']}, {paper.ACCESS_BAND['upper']}] around "
        f"{paper.ACCESS_BAND['midpoint']}."
    )
    band_cmp = paper.compare(
        [
            ("access band", "midpoint", paper.ACCESS_BAND["midpoint"], band.midpoint),
            ("access band", "lower (bootstrap 95%)", paper.ACCESS_BAND["lower"], band.interval[0]),
            ("access band", "upper (bootstrap 95%)", paper.ACCESS_BAND["upper"], band.interval[1]),
        ],
        tolerance=0.05,
    )
    note_differences(report, "Access band", band_cmp)
    access.tables.append(("Access band: paper and ours (tolerance 0.05 in Lambda)", band_cmp))
    save_table(report, access, "access_band", band_cmp)
    fig, ax = plt.subplots(figsize=(6.2, 4.2), constrained_layout=True)
    plots.access_transition(
        means,
        curve,
        band.band,
        band.interval,
        band.midpoint,
        (paper.ACCESS_BAND["lower"], paper.ACCESS_BAND["upper"]),
        band_label=f"{band.quantiles[0]:.0%}-{band.quantiles[1]:.0%}",
        ax=ax,
    )
    save_figure(report, access, fig, "access_transition_band")
    fig, ax = plt.subplots(figsize=(5.8, 4.2), constrained_layout=True)
    plots.regime_map(means, band.interval, ax=ax)
    report.access_interval = band.interval
    save_figure(report, access, fig, "regime_map")
    report.sections.append(access)


def predictive_section(
    report: Report, means: pd.DataFrame, opts: AnalysisOptions, partial: str | None
) -> None:
    """Tables 1 and 2: which coordinates predict error."""
    import matplotlib.pyplot as plt

    predictive = Section(
        "Predictive validation of the regime coordinates (Tables 1 and 2)", partial=partial
    )
    t1 = paper.table1_comparison(
        cross_validation(means, seed=opts.seed, log_coverage=opts.log_coverage).summary()
    )
    t2 = paper.table2_comparison(held_out_levels(means, log_coverage=opts.log_coverage).summary())
    for name, label, table in (
        ("table1", "Table 1 (5-fold CV)", t1),
        ("table2", "Table 2 (held-out levels)", t2),
    ):
        save_table(report, predictive, name, table)
        note_differences(report, label, table)
        predictive.tables.append((label, table))
    predictive.text.append(
        "Quadratic ridge regression (degree-2 features, standardized, alpha = 1) on "
        "condition means, Lambda entering as "
        + ("log10 Lambda" if opts.log_coverage else "raw Lambda (option --raw-coverage)")
        + "; scores averaged over folds."
    )
    fig, axes = plt.subplots(2, 3, figsize=(10, 6.2), constrained_layout=True)
    plots.predictive_bars(t1, "", axes=axes[0])
    plots.predictive_bars(t2, "", axes=axes[1])
    axes[0][0].set_ylabel("5-fold CV")
    axes[1][0].set_ylabel("held-out levels")
    fig.suptitle(
        "Predictive validation (Tables 1 and 2): 5-fold CV (top) and held-out levels "
        "(bottom), ours beside the paper's"
    )
    save_figure(report, predictive, fig, "predictive_comparison")
    report.sections.append(predictive)


def staleness_section(
    report: Report, runs: pd.DataFrame, opts: AnalysisOptions, partial: str | None
) -> None:
    """Table 3: staleness response families, and the best family's gain over linear."""
    import matplotlib.pyplot as plt

    stale = Section("Staleness limit: response families (Table 3)", partial=partial)
    fits = staleness_families(
        runs, coverage_threshold=opts.coverage_threshold, n_boot=opts.n_boot, seed=opts.seed
    )
    t3 = paper.table3_comparison(fits.scores)
    save_table(report, stale, "table3", t3)
    note_differences(report, "Table 3", t3)
    stale.tables.append(("Table 3 (group-CV RMSE, run level)", t3))
    gains = fits.gains.copy()
    published = [paper.STALENESS_GAIN[subset_kind(label)] for label in gains["subset"]]
    for position, column in enumerate(("best", "reduction", "lower", "upper")):
        gains[f"paper_{column}"] = [values[position] for values in published]
    if opts.coverage_threshold != paper.CONNECTED_THRESHOLD:
        stale.text.append(
            f"The connected subset here is Lambda > {opts.coverage_threshold:g}; the paper's "
            f"is Lambda > {paper.CONNECTED_THRESHOLD:g}, so that row compares different subsets."
        )
    save_table(report, stale, "staleness_gain", gains)
    stale.tables.append(
        ("RMSE reduction of the best family over linear (paired condition bootstrap, 95%)", gains)
    )
    for _, row in gains.iterrows():
        if row["best"] != row["paper_best"]:
            report.differences.append(
                f"Staleness ({row['subset']}): our best family is {row['best']}, the "
                f"paper's {row['paper_best']}"
            )
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), constrained_layout=True)
    for ax, (subset, params) in zip(axes, fits.curves.items(), strict=True):
        connected = runs["coverage"] > opts.coverage_threshold
        points = runs if subset_kind(subset) == "all" else runs[connected]
        xs = np.linspace(points["staleness"].min(), points["staleness"].max(), 200)
        curves = pd.concat(
            [
                pd.DataFrame(
                    {"family": f.name, "staleness": xs, "error": f.func(xs, *params[f.name])}
                )
                for f in FAMILIES
            ]
        )
        scores = fits.scores[fits.scores["subset"] == subset].set_index("family")["cv_rmse"]
        plots.staleness_response(
            points, curves, scores.to_dict(), ax=ax, title=f"Staleness response ({subset})"
        )
    fig.suptitle("Staleness limit (Table 3): response families fitted to run-level error")
    save_figure(report, stale, fig, "staleness_response")
    report.sections.append(stale)


def encounter_section(report: Report, means: pd.DataFrame, partial: str | None) -> None:
    """Measured encounter rates against the lemma, and Gamma."""
    import matplotlib.pyplot as plt

    encounters = Section("Encounter lemma and propagation inefficiency Gamma", partial=partial)
    checked = encounter_check(means)
    check = checked.to_frame()
    summary = checked.summary()
    encounters.text.append(
        "Measured pair encounter rates against the lemma 8 v_r r_c / (pi A) times the "
        "finite-box factor c = 1 - 4 r_c/(pi L) + r_c^2/(pi L^2); Gamma = measured AoI over "
        "the ideal AoI pi^2 r_c / (8 v_r Lambda)."
    )
    encounters.tables.append(("Encounter rates and Gamma over the factorial", summary))
    save_table(
        report,
        encounters,
        "encounters",
        check[
            [
                "condition",
                "n_robots",
                "arena_side",
                "comm_radius",
                "target_speed",
                "coverage",
                "pair_encounter_rate",
                "pair_rate_predicted",
                "rate_ratio",
                "aoi",
                "aoi_ideal",
                "gamma",
            ]
        ],
    )
    fig, ax = plt.subplots(figsize=(4.8, 4.2), constrained_layout=True)
    plots.encounter_rates(check, ax=ax)
    save_figure(report, encounters, fig, "encounter_rates")
    report.sections.append(encounters)


def motion_section(
    report: Report,
    crw: pd.DataFrame,
    lawn: pd.DataFrame,
    opts: AnalysisOptions,
    partial: str | None = None,
) -> None:
    """Motion robustness: the factorial under crw and lawnmower robots."""
    import matplotlib.pyplot as plt

    section = Section("Robustness to structured search motion", partial=partial)
    means = {"correlated random walk": _means(crw), "randomized lawnmower": _means(lawn)}
    frames = [
        motion_robustness(m, p, n_boot=opts.n_boot, seed=opts.seed).to_frame()
        for p, m in means.items()
    ]
    table = pd.concat(frames, ignore_index=True)
    save_table(report, section, "motion_robustness", table)
    section.tables.append(
        ("Spearman rho of log10 Lambda vs error, and median error by Lambda tertile", table)
    )
    lawn_row = table.iloc[1]
    cmp = paper.compare(
        [
            ("lawnmower", "Spearman rho", paper.MOTION["rho"], lawn_row["spearman_rho"]),
            ("lawnmower", "rho 95% lower", paper.MOTION["rho_lower"], lawn_row["rho_lower"]),
            ("lawnmower", "rho 95% upper", paper.MOTION["rho_upper"], lawn_row["rho_upper"]),
            (
                "lawnmower",
                "median error, lowest third",
                paper.MOTION["median_low"],
                lawn_row["median_error_low_lambda"],
            ),
            (
                "lawnmower",
                "median error, highest third",
                paper.MOTION["median_high"],
                lawn_row["median_error_high_lambda"],
            ),
        ]
    )
    note_differences(report, "Motion robustness", cmp)
    section.tables.append(("Lawnmower: paper and ours", cmp))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    plots.error_vs_coverage(means, ax=axes[0])
    vmax = max(float(m["error"].max()) for m in means.values())
    for ax, (label, m), tag in zip(axes[1:], means.items(), "BC", strict=True):
        plots.regime_map(
            m, report.access_interval, ax=ax, title=f"({tag}) {label}", vmax=vmax,
            band_label="factorial's access band (95%)",
        )  # fmt: skip
    fig.suptitle("Robustness to structured search motion: the factorial under two motions")
    save_figure(report, section, fig, "motion_robustness")
    report.sections.append(section)


def geometry_section(report: Report, runs: pd.DataFrame, partial: str | None = None) -> None:
    """The geometry limit: error against target speed, toward e_inf."""
    import matplotlib.pyplot as plt

    section = Section("Geometry limit: saturation under fast target motion", partial=partial)
    table = geometry_limit(_means(runs)).to_frame()
    save_table(report, section, "geometry", table)
    fastest = table[table["target_speed"] == table["target_speed"].max()]
    section.text.append(
        f"The geometry reference e_inf = {theory.GEOMETRY_ERROR:.4f} (exact; the paper "
        f"rounds to {paper.GEOMETRY_REFERENCE}). At the fastest target, v_t = "
        f"{fastest['target_speed'].iloc[0]:g} m/s: "
        + ", ".join(f"{r.protocol} {r.error:.3f}" for r in fastest.itertuples())
        + "."
    )
    section.tables.append(("Error by target speed and protocol", table))
    fig, ax = plt.subplots(figsize=(5.6, 4.0), constrained_layout=True)
    plots.geometry_saturation(table, theory.GEOMETRY_ERROR, ax=ax)
    save_figure(report, section, fig, "geometry_saturation")
    report.sections.append(section)


def sweep_section(
    report: Report, runs: pd.DataFrame, name: str, title: str, partial: str | None = None
) -> None:
    """A one-at-a-time sweep study: condition means and one panel per swept field."""
    import matplotlib.pyplot as plt

    section = Section(title, partial=partial)
    means = _means(runs)
    table = means[list(SUMMARY_COLUMNS)]
    save_table(report, section, name, table)
    groups = [g for g in dict.fromkeys(means["group"]) if g.startswith("sweep:")]
    size = (max(5.5, 3.6 * len(groups)), 3.8)
    fig, axes = plt.subplots(1, len(groups), figsize=size, constrained_layout=True, squeeze=False)
    plots.sweep_panels(means, axes=axes[0])
    fig.suptitle(f"{title}: error of none, pairwise and oracle")
    save_figure(report, section, fig, name)
    section.text.append("none / pairwise / oracle on the same trajectories (common seeds).")
    report.sections.append(section)


def generic_section(
    report: Report, name: str, runs: pd.DataFrame, partial: str | None = None
) -> None:
    """Any other study: its condition means and a regime map."""
    import matplotlib.pyplot as plt

    section = Section(f"Study {name}", partial=partial)
    means = _means(runs)
    save_table(report, section, f"{name}_condition_means", means)
    section.tables.append(
        (
            "Condition means",
            means[[c for c in SUMMARY_COLUMNS if c in means]],
        )
    )
    fig, ax = plt.subplots(figsize=(5.8, 4.2), constrained_layout=True)
    plots.regime_map(
        means, report.access_interval, ax=ax, title=f"Study {name}: regime map",
        band_label="factorial's access band (95%)",
    )  # fmt: skip
    save_figure(report, section, fig, f"{name}_regime_map")
    report.sections.append(section)
