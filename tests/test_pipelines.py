"""``kinetrack reproduce --quick`` end to end: every figure and table, valid files."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
from PIL import Image

from kinetrack.cli import main

FIGURES = (
    "access_transition_band",
    "regime_map",
    "predictive_comparison",
    "motion_robustness",
    "staleness_response",
    "geometry_saturation",
    "mechanism_sweeps",
    "coverage_sweep",
    "encounter_rates",
)
TABLES = (
    "table1",
    "table2",
    "table3",
    "access_band",
    "staleness_gain",
    "motion_robustness",
    "geometry",
    "mechanism_sweeps",
    "coverage_sweep",
    "encounters",
    "scenarios",
    "units",
)


@pytest.fixture
def quick_report(quick_extended_report):
    """The session's ``reproduce --quick --extended`` (tests/conftest.py), read only: it
    holds every section of the paper's quick report. The plain ``--quick`` command, on a
    store it resumes, runs in the docs test of docs/howto/reproduce.md."""
    return quick_extended_report


def test_every_figure_is_valid_png_and_svg(quick_report):
    for name in FIGURES:
        with Image.open(quick_report / "figures" / f"{name}.png") as image:
            image.verify()
            assert image.format == "PNG"
        root = ET.parse(quick_report / "figures" / f"{name}.svg").getroot()
        assert root.tag.endswith("svg")


def test_every_table_in_csv_and_markdown(quick_report):
    import pandas as pd

    for name in TABLES:
        frame = pd.read_csv(quick_report / "tables" / f"{name}.csv")
        assert len(frame) > 0
        assert (quick_report / "tables" / f"{name}.md").read_text().startswith("|")
    t1 = pd.read_csv(quick_report / "tables" / "table1.csv")
    assert {"paper", "ours", "difference", "agrees"} <= set(t1.columns)
    assert len(t1) == 9


def test_report_is_self_contained_and_honest(quick_report):
    html = (quick_report / "report.html").read_text()
    figures = list((quick_report / "figures").glob("*.png"))
    assert len(figures) > len(FIGURES)  # the paper's and the extended sections'
    assert html.count("data:image/png;base64,") == len(figures)
    assert "QUICK MODE" in html and "wall time" in html and "Scenario parameters" in html
    md = (quick_report / "report.md").read_text()
    assert "Agreement with the paper" in md and "paper" in md


def test_analyze_existing_stores(quick_report, tmp_path, capsys):
    from kinetrack.analysis.options import AnalysisOptions
    from kinetrack.report import analyze_stores

    stores = quick_report / "store"
    out = tmp_path / "analysis"
    # The command itself, with its default resamples, runs in the docs test of
    # docs/howto/reproduce.md; here the library verb, with few, checks what it writes.
    chosen = [stores / "factorial-quick", stores / "geometry-quick"]
    analyze_stores(chosen, out, options=AnalysisOptions(n_boot=50))
    md = (out / "report.md").read_text()
    assert "Table 1" in md and "Geometry limit" in md and "Robustness" not in md
    assert (out / "figures" / "geometry_saturation.svg").exists()
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(tmp_path / "nothing-here"), "--out", str(out)])
    assert info.value.code == 2
    assert "store " in (err := capsys.readouterr().err) and "does not exist" in err
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(tmp_path / "empty"), "--out", str(out)])
    assert info.value.code == 2
    assert "holds no kinetrack study" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # checked before any file is written
        main(
            [
                "analyze",
                str(stores / "factorial-quick"),
                "--out",
                str(tmp_path / "t"),
                "--connected-threshold",
                "50",
            ]
        )
    assert info.value.code == 2 and not (tmp_path / "t").exists()
    assert "--connected-threshold must leave at least 5" in capsys.readouterr().err


def test_report_refuses_a_foreign_directory(tmp_path, cli):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "report.html").write_text("my own report")
    code, _, err = cli("reproduce", "--out", foreign, "--quick")
    assert code == 2 and "is not a kinetrack report directory" in err
    assert (foreign / "report.html").read_text() == "my own report"
    assert sorted(p.name for p in foreign.iterdir()) == ["report.html"]


def test_a_report_with_nothing_to_compare_does_not_say_it_agrees(reference_table, tmp_path, cli):
    """A study of one's own has no value in the paper: the command said "every compared
    number agrees with the paper" while the report said nothing was compared."""
    code, out, err = cli("analyze", tmp_path / "reference", "--out", tmp_path / "report")
    assert code == 0, err
    assert "no number here has a value in the paper to compare with" in out
    assert "agrees" not in out
    assert (
        "Nothing in this report has a value in the paper"
        in (tmp_path / "report" / "report.md").read_text()
    )
