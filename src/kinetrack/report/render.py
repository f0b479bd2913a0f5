"""Render what the sections produced: tables as CSV and Markdown, figures as PNG and SVG,
``report.md`` and a self-contained ``report.html``. Nothing here analyses data."""

from __future__ import annotations

import base64
import datetime as dt
import html
import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from kinetrack.analysis import paper
from kinetrack.config import FIELD_NAMES, PARAMETER_UNITS
from kinetrack.metric_names import METRIC_UNITS
from kinetrack.outputs import write_csv, write_text
from kinetrack.studies.catalog import PAPER_STUDIES

FIGURES = "figures"
TABLES = "tables"


@dataclass
class Section:
    """One report section: text paragraphs, figures and tables. ``partial`` says, when
    set, that the section was built from an incomplete store (every file is marked)."""

    title: str
    text: list[str] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    tables: list[tuple[str, pd.DataFrame]] = field(default_factory=list)
    partial: str | None = None


@dataclass
class Report:
    """What was written: sections, files, the disagreements with the paper, warnings."""

    out: Path
    sections: list[Section] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    compared: int = 0  # numbers set beside a value of the paper
    mark: str | None = None  # on every figure: "quick: 2 replicates, 100 s runs"
    access_interval: tuple[float, float] | None = None  # the factorial's, once fitted


def save_table(report: Report, section: Section, name: str, table: pd.DataFrame) -> None:
    """Write ``tables/NAME.csv`` and ``.md``; a partial section's tables say so."""
    folder = report.out / TABLES
    folder.mkdir(parents=True, exist_ok=True)
    if section.partial:
        table = table.assign(partial_data=section.partial)
    write_csv(table, folder / f"{name}.csv")
    header = f"> PARTIAL DATA: {section.partial}\n\n" if section.partial else ""
    write_text(folder / f"{name}.md", header + paper.to_markdown(table) + "\n")
    report.files += [folder / f"{name}.csv", folder / f"{name}.md"]


def save_figure(report: Report, section: Section, fig, name: str) -> None:
    """Write ``figures/NAME.png`` and ``.svg``; a quick report's or a partial section's
    figures say so on every panel."""
    from kinetrack import plots
    from kinetrack.plots.style import stamp

    partial = f"PARTIAL DATA: {section.partial}" if section.partial else None
    stamp(fig, [report.mark, partial])
    stem = report.out / FIGURES / name
    paths = plots.save(fig, stem)
    report.files += paths
    section.figures.append(paths[0])


def note_differences(report: Report, label: str, table: pd.DataFrame) -> None:
    """Add every row of a paper comparison that disagrees to the report's list."""
    report.compared += len(table)
    for _, row in table[~table["agrees"]].iterrows():
        report.differences.append(
            f"{label}: {row['row']} {row['quantity']}: ours {row['ours']:.3f}, "
            f"paper {row['paper']:.3f} (difference {row['difference']:+.3f})"
        )


def scenario_table(tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One row per study: runs, conditions, replicates, seed and each parameter."""
    rows = []
    for name, runs in tables.items():
        row = {
            "study": name,
            "runs": len(runs),
            "conditions": runs["condition"].nunique(),
            "replicates": runs["replicate"].nunique(),
            "seed": int(runs["seed"].iloc[0]) if len(runs) else math.nan,
        }
        for field_name in (f for f in FIELD_NAMES if f in runs):  # unset options: absent
            values = runs[field_name].unique()
            row[field_name] = values[0] if len(values) == 1 else "varied"
        rows.append(row)
    return pd.DataFrame(rows)


def units_table() -> pd.DataFrame:
    """Every metric and parameter with its unit ("1": dimensionless)."""
    rows = [{"name": k, "kind": "metric", "unit": v} for k, v in METRIC_UNITS.items()]
    rows += [{"name": k, "kind": "parameter", "unit": v} for k, v in PARAMETER_UNITS.items()]
    return pd.DataFrame(rows)


def write_documents(
    report: Report, tables, version: str, wall: float | None, notes: list[str]
) -> None:
    """Write ``report.md`` and ``report.html`` from the sections."""
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    params = scenario_table(tables)
    units = units_table()
    summary = Section("Scenario parameters")
    save_table(report, summary, "scenarios", params)
    save_table(report, summary, "units", units)
    wall_text = f"{wall:.1f} s" if wall is not None else "n/a"
    if report.differences:
        verdict = [
            "Where our numbers differ from the paper's by more than the tolerance "
            f"({paper.AGREEMENT_TOLERANCE} in error units unless stated), both are "
            "shown; nothing was tuned to match:"
        ] + [f"- {d}" for d in report.differences]
    elif report.compared == 0:
        verdict = [
            "Nothing in this report has a value in the paper to compare with: the paper's "
            f"numbers come from its own studies ({', '.join(PAPER_STUDIES)})."
        ]
    else:
        verdict = [
            f"Every compared number ({report.compared}) agrees with the paper within the tolerance."
        ]
    md = ["# kinetrack report", "", f"kinetrack {version}, {when}, wall time {wall_text}.", ""]
    md += [f"- **{w}**" for w in report.warnings] + ([""] if report.warnings else [])
    md += [f"- {n}" for n in notes] + ([""] if notes else [])
    md += ["## Agreement with the paper", ""] + verdict + [""]
    for section in report.sections:
        md += [f"## {section.title}", ""]
        md += [f"**PARTIAL DATA: {section.partial}**", ""] if section.partial else []
        md += section.text + [""]
        for caption, table in section.tables:
            md += [f"**{caption}**", "", paper.to_markdown(table), ""]
        for figure in section.figures:
            md += [f"![{figure.stem}]({figure.relative_to(report.out).as_posix()})", ""]
    md += ["## Scenario parameters", "", paper.to_markdown(params), ""]
    md += ["## Units", "", paper.to_markdown(units), ""]
    write_text(report.out / "report.md", "\n".join(md))

    body = [
        f"<h1>kinetrack report</h1><p>kinetrack {html.escape(version)}, {when}, wall time "
        f"{wall_text}.</p>"
    ]
    body += [f"<p class='disagree'><b>{html.escape(w)}</b></p>" for w in report.warnings]
    body += [f"<p>{html.escape(n)}</p>" for n in notes]
    body.append("<h2>Agreement with the paper</h2><p>" + html.escape(verdict[0]) + "</p>")
    if report.differences:
        body.append(
            "<ul>" + "".join(f"<li>{html.escape(d)}</li>" for d in report.differences) + "</ul>"
        )
    for section in report.sections:
        body.append(f"<h2>{html.escape(section.title)}</h2>")
        if section.partial:
            body.append(
                f"<p class='disagree'><b>PARTIAL DATA: {html.escape(section.partial)}</b></p>"
            )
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
    body.append("<h2>Units</h2>" + _html_table(units))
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
    write_text(report.out / "report.html", document)
    report.files += [report.out / "report.md", report.out / "report.html"]


def _html_table(table: pd.DataFrame) -> str:
    formatted = table.copy()
    if "agrees" in formatted:
        formatted["agrees"] = formatted["agrees"].map({True: "yes", False: "NO"})
    return formatted.to_html(index=False, float_format=lambda v: f"{v:.4g}", border=0)


def guarded(report: Report, title: str, partial: str | None, section, *args) -> None:
    """Run one section's analyses. On an incomplete store an analysis may lack the runs it
    needs (a split with two coverage levels, a comparison with no pairs yet): the report
    then says so in that section's place instead of failing. On a complete store every
    error is a bug and is raised."""
    try:
        section(report, *args)
    except Exception as exc:  # noqa: BLE001 (re-raised unless the data are partial)
        if partial is None:
            raise
        reason = f"{type(exc).__name__}: {exc}"
        skipped = Section(title, partial=partial)
        skipped.text.append(
            "Not enough finished runs for this analysis yet "
            f"({reason}); finish the study and analyse it again."
        )
        report.sections.append(skipped)
        report.warnings.append(f"{title}: skipped on partial data ({reason})")
