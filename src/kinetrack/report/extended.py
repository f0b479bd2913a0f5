"""Report sections of the studies beyond the paper (``reproduce --extended``): one function
per study, each running that study's analyses and adding text with numbers and
intervals, tables (CSV and Markdown) and figures (PNG and SVG)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from kinetrack.analysis.contacts import contact_rate_check, gap_survival
from kinetrack.analysis.groups import group_counts, split_access_bands
from kinetrack.analysis.lineage import gamma_agreement
from kinetrack.analysis.links import link_loss_check
from kinetrack.analysis.options import AnalysisOptions
from kinetrack.analysis.paired import helpful_range, paired_effect
from kinetrack.analysis.tables import condition_means
from kinetrack.analysis.targets import bandwidth_coupling, error_by_targets
from kinetrack.plots import ERROR, LAMBDA
from kinetrack.plots.extended import holds_grid, lines_by, paired_effects, prediction_scatter
from kinetrack.report.render import Report, Section, save_figure, save_table


def _interval(low: float, high: float, digits: int = 3) -> str:
    return f"[{low:.{digits}f}, {high:.{digits}f}]"


def _add(report: Report, section: Section, name: str, caption: str, table: pd.DataFrame):
    save_table(report, section, name, table)
    section.tables.append((caption, table))


SPLIT_RESAMPLES = 200
"""Bootstrap resamples of each split's access band (at most: ``n_boot`` if smaller).
A split is a small fixed design, and each resample is a fit."""


def heterogeneous_section(
    report: Report,
    runs: pd.DataFrame,
    opts: AnalysisOptions,
    reference: tuple[float, float] | None = None,
    partial: str | None = None,
) -> None:
    """Mixed teams: the access band fitted per split, against the homogeneous band
    (``reference``: the factorial's 95% interval of the inflection)."""
    section = Section("Mixed teams: does generalised coverage organise access?", partial=partial)
    counted = group_counts(runs)
    means = condition_means(counted)
    means["relays"] = means["condition"].map(counted.groupby("condition")["count_relays"].first())
    bands = split_access_bands(
        counted.rename(columns={"count_relays": "relays"}),
        "relays",
        reference,
        n_boot=min(opts.n_boot, SPLIT_RESAMPLES),
        seed=opts.seed,
    )
    _add(report, section, "heterogeneous_bands", "Access band per split (relays of 20)", bands)
    lines = [
        f"{int(row.relays)} relays: midpoint {row.midpoint:.3f}, 95% "
        f"{_interval(row.interval_low, row.interval_high)}"
        for row in bands.itertuples()
    ]
    text = (
        "Teams of 20 robots mix fast scouts (3 m/s) with slow relays (1 m/s, twice the radio "
        "range) at the same total footprint; coverage Lambda = sum pi r_c,i^2 / A. "
        "Access-band inflection per split: " + "; ".join(lines) + "."
    )
    if reference is not None:
        overlap = int(bands["overlaps_reference"].sum())
        text += (
            f" The homogeneous factorial's interval is {_interval(*reference)}; {overlap} of "
            f"{len(bands)} splits overlap it. Generalised coverage places the transition "
            "within a factor of "
            f"{bands['midpoint'].max() / bands['midpoint'].min():.1f} across splits."
        )
    section.text.append(text)
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    lines_by(
        means,
        "coverage",
        "error",
        "relays",
        "error_se",
        ax,
        logx=True,
        xlabel=LAMBDA,
        ylabel=ERROR,
        title="Error against generalised coverage, per split",
    )
    save_figure(report, section, fig, "heterogeneous_access")
    report.sections.append(section)


def multi_target_section(
    report: Report, runs: pd.DataFrame, opts: AnalysisOptions, partial: str | None = None
) -> None:
    """Several targets: error against K, and the cost of a bandwidth of 1 per step."""
    section = Section("Several targets and a bandwidth limit", partial=partial)
    errors = error_by_targets(runs)
    coupling = bandwidth_coupling(runs, n_boot=opts.n_boot, seed=opts.seed)
    _add(report, section, "multi_target_error", "Error per team size, bandwidth and K", errors)
    _add(report, section, "bandwidth_coupling", "Bandwidth 1 minus unlimited (paired)", coupling)
    worst = coupling.loc[coupling["difference"].idxmax()]
    unlimited = errors[errors["bandwidth_limit"] == 0]
    slopes = unlimited.groupby("n_robots")["slope_per_doubling"].first()
    section.text.append(
        "With unlimited bandwidth each target spreads on its own: the error changes by "
        + ", ".join(f"{v:+.4f} (N = {n})" for n, v in slopes.items())
        + " per doubling of K. Receiving one estimate per step couples the targets: the "
        f"largest cost is {worst.difference:+.4f} (95% {_interval(worst.lower, worst.upper, 4)}"
        f", {worst.relative:+.1%}) at N = {int(worst.n_robots)}, K = {int(worst.n_targets)}; "
        f"{int(coupling['significant'].sum())} of {len(coupling)} comparisons differ from 0 "
        "(K = 1 must not, and does not)."
    )
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    lines_by(
        unlimited,
        "n_targets",
        "error",
        "n_robots",
        "error_se",
        axes[0],
        logx=True,
        xlabel="targets K",
        ylabel=ERROR,
        title="Unlimited bandwidth",
    )
    paired_effects(
        coupling,
        "n_targets",
        "n_robots",
        axes[1],
        xlabel="targets K",
        ylabel="error, bandwidth 1 minus unlimited",
        title="Cost of one estimate per step",
    )
    fig.suptitle("Several targets: error against K, and the cost of a bandwidth of 1")
    save_figure(report, section, fig, "multi_target")
    report.sections.append(section)


def link_loss_section(
    report: Report, runs: pd.DataFrame, contacts: pd.DataFrame, partial: str | None = None
) -> None:
    """Lossy links: effective encounter rate from contact durations, checked."""
    section = Section("Lossy links: effective encounters", partial=partial)
    check = link_loss_check(runs, contacts)
    _add(report, section, "link_loss", "Effective encounter rate and AoI per N and p", check)
    lossy = check[check["link_success"] < 1]
    section.text.append(
        "A contact of d steps exchanges at least once with probability 1 - (1 - p)^d; "
        "averaged over the contact log this predicts the effective encounter rate. Measured "
        "(contacts whose link did succeed, from the run's own link draws) over predicted: "
        f"median {lossy['rate_ratio'].median():.3f}, range "
        f"{_interval(lossy['rate_ratio'].min(), lossy['rate_ratio'].max())} over "
        f"{len(lossy)} lossy conditions. AoI predicted as AoI(p = 1) x lambda / lambda_eff: "
        f"measured / predicted median {lossy['aoi_ratio'].median():.3f}, range "
        f"{_interval(lossy['aoi_ratio'].min(), lossy['aoi_ratio'].max())}" + _aoi_trend(lossy)
    )
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    prediction_scatter(
        check,
        "rate_predicted",
        "rate_measured",
        "link_success",
        axes[0],
        xlabel="predicted effective rate [1/s]",
        ylabel="measured [1/s]",
        title="Encounters",
    )
    prediction_scatter(
        check,
        "aoi_predicted",
        "aoi",
        "link_success",
        axes[1],
        xlabel="predicted AoI [s]",
        ylabel="measured AoI [s]",
        title="Age of information",
    )
    means = condition_means(runs, by=("condition",))
    lines_by(
        means,
        "link_success",
        "error",
        "n_robots",
        "error_se",
        axes[2],
        logx=True,
        xlabel="link success p",
        ylabel=ERROR,
        title="Error falls as p rises",
    )
    fig.suptitle("Lossy links: effective encounters and AoI, measured against predicted")
    save_figure(report, section, fig, "link_loss")
    report.sections.append(section)


def _aoi_trend(lossy: pd.DataFrame) -> str:
    """How the AoI prediction errs at the smallest p, sparsest against densest team."""
    worst = lossy[lossy["link_success"] == lossy["link_success"].min()].sort_values("n_robots")
    sparse, dense = worst.iloc[0], worst.iloc[-1]
    return (
        f"; at p = {sparse.link_success:g} measured / predicted AoI is "
        f"{sparse.aoi_ratio:.2f} at N = {int(sparse.n_robots)} and {dense.aoi_ratio:.2f} at "
        f"N = {int(dense.n_robots)} (below 1: the AoI saturates at the window length; "
        "above 1: age grows faster than the inverse rate)."
    )


def rendezvous_section(
    report: Report, runs: pd.DataFrame, opts: AnalysisOptions, partial: str | None = None
) -> None:
    """Rendezvous against the random walk on common seeds."""
    section = Section("Rendezvous: where heading to a meeting point helps", partial=partial)
    effects = paired_effect(
        runs,
        "robot_motion",
        "crw",
        "rendezvous",
        ("target_speed", "n_robots", "coverage"),
        n_boot=opts.n_boot,
        seed=opts.seed,
    )
    ranges = helpful_range(effects, "coverage", ("target_speed",))
    _add(report, section, "rendezvous_effect", "Rendezvous minus crw error (paired)", effects)
    _add(report, section, "rendezvous_range", "Coverage where rendezvous lowers error", ranges)
    parts = []
    for row in ranges.itertuples():
        span = (
            f"Lambda {row.coverage_low:.2f}"
            if row.coverage_low == row.coverage_high
            else f"Lambda {row.coverage_low:.2f} to {row.coverage_high:.2f}"
        )
        where = (
            f"lowers error at {row.levels_lowered} of {row.levels} coverage levels ({span})"
            if row.levels_lowered
            else f"lowers error significantly at none of {row.levels} coverage levels"
        )
        significance = "" if row.best_upper < 0 else ", not significant"
        parts.append(
            f"at v_t = {row.target_speed:g} m/s it {where}; its largest reduction is "
            f"{row.best_difference:+.3f} (95% {_interval(row.best_lower, row.best_upper)}, "
            f"{row.best_relative:+.0%}{significance}) at Lambda = {row.best_coverage:.2f}"
        )
    hurt = effects[effects["lower"] > 0]
    section.text.append(
        "Paired on common seeds (same starts and headings), rendezvous against crw: "
        + "; ".join(parts)
        + f". It raises error significantly at {len(hurt)} of {len(effects)} conditions"
        + (
            " (" + ", ".join(f"Lambda = {c:.2f}" for c in hurt["coverage"]) + ")"
            if len(hurt)
            else ""
        )
        + "."
    )
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    paired_effects(
        effects,
        "coverage",
        "target_speed",
        ax,
        xlabel=LAMBDA,
        ylabel="error, rendezvous minus crw",
        title="Rendezvous effect (95% bootstrap)",
    )
    save_figure(report, section, fig, "rendezvous_effect")
    report.sections.append(section)


def contacts_section(
    report: Report, runs: pd.DataFrame, contacts: pd.DataFrame, partial: str | None = None
) -> None:
    """Inter-contact times: exponential tail or not, mean against the lemma."""
    section = Section("Contacts: inter-contact times against the lemma", partial=partial)
    check = contact_rate_check(runs, contacts)
    _add(report, section, "contact_times", "Contact statistics per team size", check)
    exponential = check[check["tail_p_value"] > 0.05]
    section.text.append(
        "Pairs' mean onset-to-onset time over the lemma's inverse pair rate: "
        f"{_interval(check['interval_ratio'].min(), check['interval_ratio'].max())}"
        + (
            " (below 1: short re-contacts of a pair that just parted, and censoring, pull "
            "the mean down)"
            if check["interval_ratio"].max() < 1
            else ""
        )
        + ". The tail of "
        "the gaps beyond their median is memoryless at a rate of "
        f"{_interval(check['tail_rate_ratio'].min(), check['tail_rate_ratio'].max())} times "
        f"the lemma's; the Kolmogorov-Smirnov test keeps the exponential tail at "
        f"{len(exponential)} of {len(check)} team sizes (p > 0.05; the largest samples "
        "detect small departures)."
    )
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    lines_by(
        gap_survival(runs, contacts),
        "time",
        "survival",
        "n_robots",
        ax=ax,
        logy=True,
        xlabel="inter-contact gap t [s]",
        ylabel="P(gap > t)",
        title="Inter-contact gaps (exponential: straight line)",
    )
    save_figure(report, section, fig, "contact_gaps")
    report.sections.append(section)


def lineage_section(report: Report, factorial: pd.DataFrame, partial: str | None = None) -> None:
    """Gamma from path statistics against the measured Gamma over the factorial."""
    section = Section("Lineage: Gamma from path statistics", partial=partial)
    agreement = gamma_agreement(condition_means(factorial))
    summary = agreement.summary()
    _add(report, section, "gamma_paths", "Gamma from paths against measured", summary)
    row = summary.iloc[0]
    section.text.append(
        f"Over the {int(row['conditions'])} factorial conditions, Gamma = (1 + hops) / "
        f"(lambda_i x ideal AoI) against the measured AoI / ideal AoI: R^2 = {row['R^2']:.3f} "
        f"(log10: {row['R^2 (log10)']:.3f}), Pearson r = {row['Pearson r']:.3f}; paths over "
        f"measured median {row['median paths/measured']:.3f} (10-90%: "
        f"{_interval(row['10th pct'], row['90th pct'])})."
        + (
            " A negative R^2: the path estimate is a worse predictor of each condition's "
            "Gamma than the mean Gamma is."
            if row["R^2"] < 0
            else ""
        )
    )
    fig, ax = plt.subplots(figsize=(5.4, 4.4), constrained_layout=True)
    table = agreement.table.assign(log10_coverage=lambda t: t["coverage"].apply("log10"))
    prediction_scatter(
        table,
        "gamma_paths",
        "gamma_measured",
        "log10_coverage",
        ax,
        xlabel=r"$\Gamma$ from path statistics",
        ylabel=r"$\Gamma$ measured (AoI over the ideal AoI)",
        title=r"Propagation inefficiency $\Gamma$ over the factorial",
    )
    save_figure(report, section, fig, "gamma_paths")
    report.sections.append(section)


def readings_section(report: Report, table: pd.DataFrame, partial: str | None = None) -> None:
    """Which of the paper's conclusions hold under each model reading (``table``: the
    conclusions of every reading, :func:`~kinetrack.analysis.readings.stack_readings`)."""
    section = Section("The paper's conclusions under other model readings", partial=partial)
    _add(report, section, "readings", "Conclusions by reading", table)
    held = table.groupby("conclusion", sort=False)["holds"].all()
    section.text.append(
        "The factorial (and its lawnmower twin) run under the uninformed prior (the paper's "
        "reading), the briefed and uniform priors, and flood exchange. Holding under every "
        "reading: " + (", ".join(held[held].index) or "none") + ". Not holding under at "
        "least one: " + (", ".join(held[~held].index) or "none") + "."
    )
    fig, ax = plt.subplots(figsize=(7.5, 3.8), constrained_layout=True)
    holds_grid(table, ax)
    save_figure(report, section, fig, "readings")
    report.sections.append(section)
