"""Build the report: every analysis of MODEL.md section 8 over the available study tables,
its figures (PNG and SVG), Tables 1 to 3 (CSV and Markdown, paper beside ours), and
``report.md`` and a self-contained ``report.html``.

Data flow: run tables -> condition means -> analyses -> tidy results -> figures/tables.
"""

from __future__ import annotations

import base64
import datetime as dt
import html
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from kinetrack import plots, theory
from kinetrack.analysis import paper
from kinetrack.analysis.access import access_band
from kinetrack.analysis.limits import encounter_check, geometry_limit, motion_robustness
from kinetrack.analysis.predictive import cross_validation, held_out_levels
from kinetrack.analysis.staleness import FAMILIES, staleness_families
from kinetrack.analysis.tables import condition_means
from kinetrack.config import ConfigError
from kinetrack.outputs import claim_directory

FIGURES = "figures"
TABLES = "tables"
MARKER = ".kinetrack-report"


def claim_report_dir(out: str | Path) -> Path:
    """Make ``out`` a report directory, refusing one that holds anything else."""
    return claim_directory(out, MARKER, "report")


SUMMARY_COLUMNS = (
    "group",
    "condition",
    "protocol",
    "n_robots",
    "arena_side",
    "comm_radius",
    "target_speed",
    "coverage",
    "staleness",
    "error",
    "error_se",
    "aoi",
)


@dataclass(frozen=True)
class AnalysisOptions:
    """The analyses' options (MODEL.md section 8): access-band quantiles, Lambda as
    log10 (default) or raw in the predictive models, the connected-regime threshold of
    the staleness fits, bootstrap resamples and the seed of folds and resamples."""

    band_quantiles: tuple[float, float] = (0.25, 0.75)
    log_coverage: bool = True
    coverage_threshold: float = 0.60
    n_boot: int = 1000
    seed: int = 2026


@dataclass
class Section:
    """One report section: text paragraphs, figure stems and tables."""

    title: str
    text: list[str] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    tables: list[tuple[str, pd.DataFrame]] = field(default_factory=list)


@dataclass
class Report:
    """What was written: sections, figure and table files, and the disagreements."""

    out: Path
    sections: list[Section] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)


def _means(runs: pd.DataFrame) -> pd.DataFrame:
    return condition_means(runs, by=("condition", "protocol"))


def _save_table(report: Report, name: str, table: pd.DataFrame) -> None:
    folder = report.out / TABLES
    folder.mkdir(parents=True, exist_ok=True)
    table.to_csv(folder / f"{name}.csv", index=False)
    (folder / f"{name}.md").write_text(paper.to_markdown(table) + "\n")
    report.files += [folder / f"{name}.csv", folder / f"{name}.md"]


def _save_figure(report: Report, section: Section, fig, name: str) -> None:
    paths = plots.save(fig, report.out / FIGURES / name)
    report.files += paths
    section.figures.append(paths[0])


def _note_differences(report: Report, label: str, table: pd.DataFrame) -> None:
    for _, row in table[~table["agrees"]].iterrows():
        report.differences.append(
            f"{label}: {row['row']} {row['quantity']}: ours {row['ours']:.3f}, "
            f"paper {row['paper']:.3f} (difference {row['difference']:+.3f})"
        )


def _factorial_sections(report: Report, runs: pd.DataFrame, opts: AnalysisOptions) -> None:
    import matplotlib.pyplot as plt

    means = _means(runs)
    band = access_band(means, quantiles=opts.band_quantiles, n_boot=opts.n_boot, seed=opts.seed)
    grid = np.logspace(np.log10(means["coverage"].min()), np.log10(means["coverage"].max()), 200)
    curve = pd.DataFrame({"coverage": grid, "error": band.predict(grid)})
    access = Section("Access limit: the transition band")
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
    _note_differences(report, "Access band", band_cmp)
    access.tables.append(("Access band: paper and ours (tolerance 0.05 in Lambda)", band_cmp))
    _save_table(report, "access_band", band_cmp)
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
    _save_figure(report, access, fig, "access_transition_band")
    fig, ax = plt.subplots(figsize=(5.8, 4.2), constrained_layout=True)
    plots.regime_map(means, band.interval, ax=ax)
    _save_figure(report, access, fig, "regime_map")
    report.sections.append(access)

    predictive = Section("Predictive validation of the regime coordinates (Tables 1 and 2)")
    t1 = paper.table1_comparison(
        cross_validation(means, seed=opts.seed, log_coverage=opts.log_coverage).summary()
    )
    t2 = paper.table2_comparison(held_out_levels(means, log_coverage=opts.log_coverage).summary())
    for name, label, table in (
        ("table1", "Table 1 (5-fold CV)", t1),
        ("table2", "Table 2 (held-out levels)", t2),
    ):
        _save_table(report, name, table)
        _note_differences(report, label, table)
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
    _save_figure(report, predictive, fig, "predictive_comparison")
    report.sections.append(predictive)

    stale = Section("Staleness limit: response families (Table 3)")
    fits = staleness_families(
        runs, coverage_threshold=opts.coverage_threshold, n_boot=opts.n_boot, seed=opts.seed
    )
    t3 = paper.table3_comparison(fits.scores)
    _save_table(report, "table3", t3)
    _note_differences(report, "Table 3", t3)
    stale.tables.append(("Table 3 (group-CV RMSE, run level)", t3))
    gains = fits.gains.copy()
    gains["paper_best"] = [v[0] for v in paper.STALENESS_GAIN.values()][: len(gains)]
    gains["paper_reduction"] = [v[1] for v in paper.STALENESS_GAIN.values()][: len(gains)]
    gains["paper_lower"] = [v[2] for v in paper.STALENESS_GAIN.values()][: len(gains)]
    gains["paper_upper"] = [v[3] for v in paper.STALENESS_GAIN.values()][: len(gains)]
    _save_table(report, "staleness_gain", gains)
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
        points = runs if subset == "all" else runs[runs["coverage"] > 0.60]
        xs = np.linspace(0, points["staleness"].quantile(0.995), 200)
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
    _save_figure(report, stale, fig, "staleness_response")
    report.sections.append(stale)

    encounters = Section("Encounter lemma and propagation inefficiency Gamma")
    checked = encounter_check(means)
    check = checked.to_frame()
    summary = checked.summary()
    encounters.text.append(
        "Measured pair encounter rates against the lemma 8 v_r r_c / (pi A) times the "
        "finite-box factor c = 1 - 4 r_c/(pi L) + r_c^2/(pi L^2); Gamma = measured AoI over "
        "the ideal AoI pi^2 r_c / (8 v_r Lambda)."
    )
    encounters.tables.append(("Encounter rates and Gamma over the factorial", summary))
    _save_table(
        report,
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
    _save_figure(report, encounters, fig, "encounter_rates")
    report.sections.append(encounters)


def _motion_section(
    report: Report, crw: pd.DataFrame, lawn: pd.DataFrame, opts: AnalysisOptions
) -> None:
    import matplotlib.pyplot as plt

    section = Section("Robustness to structured search motion")
    means = {"correlated random walk": _means(crw), "randomized lawnmower": _means(lawn)}
    frames = [
        motion_robustness(m, p, n_boot=opts.n_boot, seed=opts.seed).to_frame()
        for p, m in means.items()
    ]
    table = pd.concat(frames, ignore_index=True)
    _save_table(report, "motion_robustness", table)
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
    _note_differences(report, "Motion robustness", cmp)
    section.tables.append(("Lawnmower: paper and ours", cmp))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    plots.error_vs_coverage(means, ax=axes[0])
    vmax = max(float(m["error"].max()) for m in means.values())
    for ax, (label, m), tag in zip(axes[1:], means.items(), "BC", strict=True):
        plots.regime_map(m, ax=ax, title=f"({tag}) {label}", vmax=vmax)
    _save_figure(report, section, fig, "motion_robustness")
    report.sections.append(section)


def _geometry_section(report: Report, runs: pd.DataFrame) -> None:
    import matplotlib.pyplot as plt

    section = Section("Geometry limit: saturation under fast target motion")
    table = geometry_limit(_means(runs)).to_frame()
    _save_table(report, "geometry", table)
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
    _save_figure(report, section, fig, "geometry_saturation")
    report.sections.append(section)


def _sweep_section(report: Report, runs: pd.DataFrame, name: str, title: str) -> None:
    import matplotlib.pyplot as plt

    section = Section(title)
    means = _means(runs)
    table = means[list(SUMMARY_COLUMNS)]
    _save_table(report, name, table)
    groups = [g for g in dict.fromkeys(means["group"]) if g.startswith("sweep:")]
    fig, axes = plt.subplots(
        1, len(groups), figsize=(3.6 * len(groups), 3.4), constrained_layout=True, squeeze=False
    )
    plots.sweep_panels(means, axes=axes[0])
    _save_figure(report, section, fig, name)
    section.text.append("none / pairwise / oracle on the same trajectories (common seeds).")
    report.sections.append(section)


def build_report(
    tables: dict[str, pd.DataFrame],
    out: str | Path,
    *,
    started: float | None = None,
    options: AnalysisOptions | None = None,
    notes: list[str] | None = None,
) -> Report:
    """Run every analysis the available studies allow and write the report under ``out``.

    ``tables`` maps a study name (``factorial``, ``factorial-lawnmower``, ``geometry``,
    ``base-sweeps``, ``coverage-sweep``, or any other) to its run table. ``started`` is a
    ``time.monotonic()`` reading; the report's wall time runs from it to the writing.
    """
    from kinetrack import __version__

    opts = options or AnalysisOptions()
    q0, q1 = opts.band_quantiles
    if not 0 < q0 < q1 < 1:
        raise ConfigError(f"band quantiles must satisfy 0 < low < high < 1 (got {q0}, {q1})")
    report = Report(claim_report_dir(out))
    if "factorial" in tables:
        _factorial_sections(report, tables["factorial"], opts)
    if "factorial" in tables and "factorial-lawnmower" in tables:
        _motion_section(report, tables["factorial"], tables["factorial-lawnmower"], opts)
    if "geometry" in tables:
        _geometry_section(report, tables["geometry"])
    if "base-sweeps" in tables:
        _sweep_section(
            report,
            tables["base-sweeps"],
            "mechanism_sweeps",
            "Mechanism sweeps around the base condition",
        )
    if "coverage-sweep" in tables:
        _sweep_section(
            report,
            tables["coverage-sweep"],
            "coverage_sweep",
            "Coverage sweep through the access transition",
        )
    for name, runs in tables.items():
        if name not in (
            "factorial",
            "factorial-lawnmower",
            "geometry",
            "base-sweeps",
            "coverage-sweep",
        ):
            _generic_section(report, name, runs)
    wall = time.monotonic() - started if started is not None else None
    _write_documents(report, tables, __version__, wall, notes or [])
    return report


def _generic_section(report: Report, name: str, runs: pd.DataFrame) -> None:
    import matplotlib.pyplot as plt

    section = Section(f"Study {name}")
    means = _means(runs)
    _save_table(report, f"{name}_condition_means", means)
    section.tables.append(
        (
            "Condition means",
            means[[c for c in SUMMARY_COLUMNS if c in means]],
        )
    )
    fig, ax = plt.subplots(figsize=(5.8, 4.2), constrained_layout=True)
    plots.regime_map(means, ax=ax, title=f"{name}: regime map")
    _save_figure(report, section, fig, f"{name}_regime_map")
    report.sections.append(section)


def _scenario_table(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    from kinetrack.config import FIELD_NAMES

    rows = []
    for name, runs in tables.items():
        row = {
            "study": name,
            "runs": len(runs),
            "conditions": runs["condition"].nunique(),
            "replicates": runs["replicate"].nunique(),
            "seed": int(runs["seed"].iloc[0]) if len(runs) else math.nan,
        }
        for field_name in FIELD_NAMES:
            values = runs[field_name].unique()
            row[field_name] = values[0] if len(values) == 1 else "varied"
        rows.append(row)
    return pd.DataFrame(rows)


def _write_documents(
    report: Report, tables, version: str, wall: float | None, notes: list[str]
) -> None:
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    params = _scenario_table(tables)
    _save_table(report, "scenarios", params)
    wall_text = f"{wall:.1f} s" if wall is not None else "n/a"
    if report.differences:
        verdict = [
            "Where our numbers differ from the paper's by more than the tolerance "
            f"({paper.AGREEMENT_TOLERANCE} in error units unless stated), both are "
            "shown; nothing was tuned to match:"
        ] + [f"- {d}" for d in report.differences]
    else:
        verdict = ["Every compared number agrees with the paper within the tolerance."]
    md = ["# kinetrack report", "", f"kinetrack {version}, {when}, wall time {wall_text}.", ""]
    md += [f"- {n}" for n in notes] + ([""] if notes else [])
    md += ["## Agreement with the paper", ""] + verdict + [""]
    for section in report.sections:
        md += [f"## {section.title}", ""] + section.text + [""]
        for caption, table in section.tables:
            md += [f"**{caption}**", "", paper.to_markdown(table), ""]
        for figure in section.figures:
            md += [f"![{figure.stem}]({figure.relative_to(report.out).as_posix()})", ""]
    md += ["## Scenario parameters", "", paper.to_markdown(params), ""]
    (report.out / "report.md").write_text("\n".join(md))

    body = [
        f"<h1>kinetrack report</h1><p>kinetrack {html.escape(version)}, {when}, wall time "
        f"{wall_text}.</p>"
    ]
    body += [f"<p>{html.escape(n)}</p>" for n in notes]
    body.append("<h2>Agreement with the paper</h2><p>" + html.escape(verdict[0]) + "</p>")
    if report.differences:
        body.append(
            "<ul>" + "".join(f"<li>{html.escape(d)}</li>" for d in report.differences) + "</ul>"
        )
    for section in report.sections:
        body.append(f"<h2>{html.escape(section.title)}</h2>")
        body += [f"<p>{html.escape(t)}</p>" for t in section.text]
        for caption, table in section.tables:
            body.append(f"<h4>{html.escape(caption)}</h4>" + _html_table(table))
        for figure in section.figures:
            data = base64.b64encode(figure.read_bytes()).decode()
            body.append(
                f'<figure><img alt="{figure.stem}" src="data:image/png;base64,{data}">'
                f"<figcaption>{figure.stem}</figcaption></figure>"
            )
    body.append("<h2>Scenario parameters</h2>" + _html_table(params))
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;font-size:0.85em;margin-bottom:1em}"
        "td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}"
        ".disagree{background:#fde0c5}"
    )
    document = (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>kinetrack report"
        f"</title><style>{style}</style></head><body>{''.join(body)}</body></html>"
    )
    (report.out / "report.html").write_text(document)
    report.files += [report.out / "report.md", report.out / "report.html"]


def _html_table(table: pd.DataFrame) -> str:
    formatted = table.copy()
    if "agrees" in formatted:
        formatted["agrees"] = formatted["agrees"].map({True: "yes", False: "NO"})
    return formatted.to_html(index=False, float_format=lambda v: f"{v:.4g}", border=0)


REPRODUCE_STUDIES = (
    "factorial",
    "factorial-lawnmower",
    "geometry",
    "base-sweeps",
    "coverage-sweep",
)
QUICK_REPLICATES = 2
QUICK_DURATION = 100.0


def quick_variant(study):
    """A cheaper version of a study for smoke runs: 2 replicates, 100 s runs, every other
    sweep value (the factorial grid keeps its 4 levels, which held-out validation needs)."""
    from kinetrack.studies.spec import make_study

    data = study.canonical()
    data["replicates"] = QUICK_REPLICATES
    data["base"] = {**data["base"], "duration": QUICK_DURATION}
    data["sweeps"] = {k: (v[::2] if len(v) > 3 else v) for k, v in data["sweeps"].items()}
    data["description"] = "(quick) " + data["description"]
    return make_study(data, where=f"quick {study.name}: ")


def reproduce(
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool = True,
    options: AnalysisOptions | None = None,
) -> Report:
    """Run (or reuse) every study the paper needs under ``out/store`` and build the report."""
    from kinetrack.studies.catalog import get_study
    from kinetrack.studies.executors import make_executor
    from kinetrack.studies.runner import run_study

    start = time.monotonic()
    out = claim_report_dir(out)
    pool = make_executor(executor, workers, scheduler)
    tables = {}
    for name in REPRODUCE_STUDIES:
        study = get_study(name)
        if quick:
            study = quick_variant(study)
        store = out / "store" / (f"{name}-quick" if quick else name)
        tables[name] = run_study(study, store, pool, progress=progress)
    notes = [
        f"Studies run into {out / 'store'}: "
        + ", ".join(f"{n} ({len(t)} runs)" for n, t in tables.items())
        + "."
    ]
    if quick:
        notes.append(
            f"QUICK MODE: {QUICK_REPLICATES} replicates, {QUICK_DURATION:g} s runs and "
            "every other sweep value; numbers are noisier than the full study's."
        )
    return build_report(
        tables,
        out,
        started=start,
        options=replace(options or AnalysisOptions(), n_boot=200) if quick else options,
        notes=notes,
    )
