"""The report section of the ``obstacles`` study (``reproduce --extended``): does
free-area coverage still organise the access transition on maps, and what does line of
sight cost?"""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

from kinetrack.analysis.groups import split_access_bands
from kinetrack.analysis.maps import map_geometry, map_grids, onset_rate_check
from kinetrack.analysis.options import AnalysisOptions
from kinetrack.analysis.paired import paired_effect
from kinetrack.analysis.tables import condition_means
from kinetrack.plots import ERROR, regime_map
from kinetrack.plots.extended import lines_by, paired_effects
from kinetrack.plots.maps import floor_plan
from kinetrack.report.extended import SPLIT_RESAMPLES
from kinetrack.report.render import Report, Section, save_figure, save_table

FREE_COVERAGE = r"coverage $\Lambda = \sum\pi r_c^2/A_{free}$"


def map_labels(runs: pd.DataFrame) -> pd.DataFrame:
    """A ``layout`` column: the map and whether links need sight (``cave, sight``)."""
    sight = runs["line_of_sight"].astype(bool).map({True: ", sight", False: ""})
    return runs.assign(layout=runs["map_name"].astype(str) + sight)


def obstacles_section(
    report: Report,
    runs: pd.DataFrame,
    opts: AnalysisOptions,
    reference: tuple[float, float] | None = None,
    partial: str | None = None,
) -> None:
    """Access band per map and sight setting (beside ``reference``, the empty-arena
    factorial's interval); the paired cost of line of sight."""
    section = Section("Caves and buildings: free-area coverage and line of sight", partial=partial)
    labelled = map_labels(runs)
    resamples = min(opts.n_boot, SPLIT_RESAMPLES)
    bands = split_access_bands(labelled, "layout", reference, n_boot=resamples, seed=opts.seed)
    save_table(report, section, "obstacles_bands", bands)
    section.tables.append(("Access band per map and sight setting", bands))
    effects = paired_effect(
        labelled, "line_of_sight", False, True, ("map_name", "n_robots", "coverage"),
        n_boot=opts.n_boot, seed=opts.seed,
    )  # fmt: skip
    save_table(report, section, "line_of_sight_cost", effects)
    section.tables.append(("Error with line of sight minus without (paired)", effects))
    lines = [
        f"{row.layout}: {row.midpoint:.3f} [{row.interval_low:.3f}, {row.interval_high:.3f}]"
        for row in bands.itertuples()
    ]
    worst = effects.loc[effects["difference"].idxmax()]
    text = (
        "Coverage over the free area, access inflection (95% interval) per map: "
        + "; ".join(lines)
        + "."
    )
    if reference is not None:
        text += (
            f" The empty-arena factorial's interval is [{reference[0]:.3f}, "
            f"{reference[1]:.3f}]; {int(bands['overlaps_reference'].sum())} of {len(bands)} "
            "layouts overlap it."
        )
    text += (
        f" Line of sight costs most on the {worst.map_name} map at N = {int(worst.n_robots)}:"
        f" {worst.difference:+.3f} in error (95% [{worst.lower:.3f}, {worst.upper:.3f}])."
    )
    open_map = effects[effects["map_name"] == "open"]
    if len(open_map):
        text += (
            " On the open map, with no wall to block a line, it changes error by at most "
            f"{open_map['difference'].abs().max():.3g}."
        )
    rates = onset_rate_check(map_geometry(labelled))
    save_table(report, section, "obstacles_onset_rates", rates)
    section.tables.append(("Pair onset rate against the lemma on the free area", rates))
    text += (
        " Measured pair onset rate over the lemma on the free area times the finite-box "
        "factor (median over runs): "
        + "; ".join(
            f"{row.layout}: {row.ratio_measured:.3f} with the factor measured on the map "
            f"({row.box_factor:.3f}), {row.ratio_square:.3f} with the empty square's "
            f"({row.box_factor_square:.3f})"
            for row in rates.itertuples()
            if not row.layout.endswith("sight")  # onsets are geometric: the same with sight
        )
        + "."
    )
    section.text.append(text)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    means = condition_means(labelled, by=("condition",))
    means["layout"] = map_labels(means)["layout"]
    lines_by(
        means, "coverage", "error", "layout", "error_se", axes[0], logx=True,
        xlabel=FREE_COVERAGE, ylabel=ERROR, title="Error against free-area coverage",
    )  # fmt: skip
    paired_effects(
        effects, "coverage", "map_name", axes[1], xlabel=FREE_COVERAGE,
        ylabel="error, sight minus no sight", title="Cost of line of sight (95% bootstrap)",
    )  # fmt: skip
    fig.suptitle("Caves and buildings: error against free-area coverage, cost of line of sight")
    save_figure(report, section, fig, "obstacles")
    grids = map_grids(labelled)
    fig, axes = plt.subplots(
        1, len(grids) + 1, figsize=(3.2 * len(grids) + 5, 3.6), constrained_layout=True,
        gridspec_kw={"width_ratios": [1] * len(grids) + [1.6]},
    )  # fmt: skip
    for ax, (name, (occupied, resolution)) in zip(axes, grids.items(), strict=False):
        floor_plan(occupied, resolution, ax=ax, title=name)
    regime_map(
        means,
        reference,
        ax=axes[-1],
        title="Map runs (free-area coverage)",
        band_label="empty arena's access band (95%)",
        xlabel=FREE_COVERAGE,
    )
    fig.suptitle("The bundled maps, and their runs on the regime map")
    save_figure(report, section, fig, "obstacles_regime_map")
    report.sections.append(section)
