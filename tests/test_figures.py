"""Figures that tell the truth: every report figure has a title and, in a quick report,
its quick mark on every panel; labels are words, not column names; fits stay inside the
data and the metric's domain; the regime map names its regions. Read from the SVG files
the session's ``reproduce --quick --extended`` wrote (text stays text in them), and from
figures drawn on synthetic data with known answers."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from kinetrack import plots
from kinetrack.plots import style
from kinetrack.studies.catalog import QUICK_MARK


def _svg_ids(path) -> dict[str, str]:
    """id -> text of every element with an id (titles and marks carry theirs)."""
    root = ET.parse(path).getroot()
    return {el.get("id"): "".join(el.itertext()).strip() for el in root.iter() if el.get("id")}


def _svg_texts(path) -> list[str]:
    """Every text element's text, glyphs of math text joined."""
    root = ET.parse(path).getroot()
    texts = root.iter("{http://www.w3.org/2000/svg}text")
    return ["".join("".join(t.itertext()).split()) for t in texts]


@pytest.fixture
def report_figures(quick_extended_report):
    figures = sorted((quick_extended_report / "figures").glob("*.svg"))
    assert len(figures) >= 18  # the paper's and the extended sections'
    return figures


def _titles(ids: dict[str, str]) -> list[str]:
    lines = [
        line.strip()
        for key, text in ids.items()
        if key.startswith(style.TITLE_GID)
        for line in text.splitlines()
    ]
    return [line for line in lines if line and line != QUICK_MARK]


def test_every_report_figure_has_a_title(report_figures):
    for svg in report_figures:
        titles = _titles(_svg_ids(svg))
        assert titles, f"{svg.name} has no title"
        with Image.open(svg.with_suffix(".png")) as image:  # and says it in its metadata
            title = image.info.get("Title", "").strip()
        assert title and QUICK_MARK not in title, svg.name


def test_every_quick_report_figure_carries_the_quick_mark(report_figures):
    for svg in report_figures:
        ids = _svg_ids(svg)
        marks = {k: v for k, v in ids.items() if k.startswith(style.MARK_GID + "-")}
        panels = [k for k in marks if k[len(style.MARK_GID) + 1 :].isdigit()]
        assert panels and all(marks[k] == "QUICK" for k in panels), svg.name
        assert any(QUICK_MARK in text for text in ids.values()), svg.name


def test_report_labels_are_words_not_column_names(report_figures):
    column_name = re.compile(r"[a-z0-9]_[a-z]")
    for svg in report_figures:
        named = [t for t in _svg_texts(svg) if column_name.search(t)]
        assert not named, f"{svg.name}: {named}"


def test_analyze_marks_the_figures_of_quick_stores(quick_extended_report, tmp_path):
    from kinetrack.analysis.options import AnalysisOptions
    from kinetrack.report import analyze_stores

    stores = quick_extended_report / "store"
    analyze_stores([stores / "geometry-quick"], tmp_path / "a", options=AnalysisOptions(n_boot=20))
    ids = _svg_ids(tmp_path / "a" / "figures" / "geometry_saturation.svg")
    assert any(QUICK_MARK in text for text in ids.values())


def test_a_full_figure_has_no_mark_and_an_untitled_one_is_refused(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([1, 2], [3, 4])
    with pytest.raises(ValueError, match="has no title"):
        style.save(fig, tmp_path / "untitled")
    assert not list(tmp_path.iterdir())
    fig, ax = plt.subplots()
    ax.plot([1, 2], [3, 4])
    ax.set_title("what it shows")
    style.stamp(fig, [None])
    paths = style.save(fig, tmp_path / "titled")
    ids = _svg_ids(paths[1])
    assert not any(k.startswith(style.MARK_GID) for k in ids)
    assert _titles(ids) == ["what it shows"]


def _laid_out_figure(title: str):
    """Two panels with constrained layout, a legend and log ticks (math text)."""
    fig, axes = plt.subplots(1, 2, figsize=(6, 3), constrained_layout=True)
    axes[0].plot([1, 10, 100], [0.2, 0.5, 0.4], label="error")
    axes[0].set_xscale("log")
    axes[0].legend()
    axes[1].scatter([0.1, 0.5, 0.9], [1.0, 3.0, 2.0])
    axes[1].set_ylabel("a long label, to move the layout")
    fig.suptitle(title)
    return fig


def test_save_lays_a_figure_out_once_and_writes_the_png_savefig_writes(tmp_path):
    """``save`` lays the figure out once at the PNG's resolution: its PNG is the one a
    plain ``savefig`` with the layout engine writes, byte for byte."""
    title = "what it shows"
    plain = _laid_out_figure(title)
    plain.savefig(tmp_path / "plain.png", dpi=style.PNG_DPI, metadata={"Title": title})
    plt.close(plain)
    fig = _laid_out_figure(title)
    png, svg = style.save(fig, tmp_path / "saved")
    assert fig.get_layout_engine() is None
    assert png.read_bytes() == (tmp_path / "plain.png").read_bytes()
    assert _titles(_svg_ids(svg)) == [title]


def test_a_fit_is_drawn_inside_the_data_and_the_domain_and_sets_no_limits():
    fig, ax = plt.subplots()
    ax.scatter([0.2, 0.4, 0.8], [0.3, 0.5, 0.6])
    before = ax.get_ylim()
    x = np.linspace(0.0, 2.0, 21)
    (line,) = style.draw_fit(ax, x, 2.0 * x - 0.5, (0.2, 0.8), style.ERROR_DOMAIN)
    drawn = line.get_ydata()
    inside = (x >= 0.2) & (x <= 0.8) & (2.0 * x - 0.5 >= 0) & (2.0 * x - 0.5 <= 1)
    assert np.array_equal(np.isfinite(drawn), inside)
    assert np.nanmin(drawn) >= 0 and np.nanmax(drawn) <= 1
    assert ax.get_ylim() == before
    plt.close(fig)


def test_staleness_response_axis_follows_the_runs_not_a_diving_fit():
    points = pd.DataFrame({"staleness": [0.1, 0.5, 1.0, 1.5], "error": [0.1, 0.4, 0.6, 0.7]})
    xs = np.linspace(0.0, 3.0, 50)
    curves = pd.DataFrame({"family": "power law", "staleness": xs, "error": 3 * np.log(xs + 0.05)})
    ax = plots.staleness_response(points, curves, {"power law": 0.1})
    low, high = ax.get_ylim()
    assert low > -0.1 and high < 0.8  # the fit runs to -9 at X = 0 and 3.3 at X = 3
    line = [li for li in ax.get_lines() if li.get_label().startswith("power law")][0]
    shown = line.get_xdata()[np.isfinite(line.get_ydata())]
    assert shown.min() >= 0.1 and shown.max() <= 1.5
    plt.close(ax.figure)


def test_regime_map_names_its_regions_and_draws_the_geometry_line():
    means = pd.DataFrame(
        {
            "coverage": [0.05, 0.2, 1.0, 5.0, 20.0],
            "staleness": [0.05, 2.0, 0.3, 0.02, 3.0],
            "error": [0.9, 0.8, 0.4, 0.05, 0.4],
        }
    )
    ax = plots.regime_map(means, (0.6, 1.5))
    texts = {t.get_text() for t in ax.texts}
    assert set(plots.REGION_LABELS) <= texts
    lines = [li for li in ax.get_lines() if "geometry line" in li.get_label()]
    assert len(lines) == 1 and set(lines[0].get_ydata()) == {1.0}
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("access band" in t for t in legend)
    plt.close(ax.figure)


@pytest.mark.parametrize(
    ("name", "value", "shown"),
    [
        ("n_robots", 20, "$N$ = 20"),
        ("target_speed", 2.0, "$v_t$ = 2 m/s"),
        ("map_name", "cave", "map cave"),
        ("line_of_sight", True, "line of sight: on"),
        ("layout", "cave, sight", "cave, sight"),
    ],
)
def test_value_labels_are_words_and_symbols(name, value, shown):
    assert style.value_label(name, value) == shown


def test_small_integer_axes_get_plain_ticks():
    fig, ax = plt.subplots()
    ax.plot([1, 2, 4, 8], [1, 2, 3, 4])
    ax.set_xscale("log")
    style.value_ticks(ax.xaxis, [1, 2, 4, 8])
    fig.canvas.draw()
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "4", "8"]
    assert not any(t.get_text() for t in ax.xaxis.get_minorticklabels())
    plt.close(fig)
