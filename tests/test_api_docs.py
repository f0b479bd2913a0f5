"""The Python API reference (docs/api.md) is the public surface, and its examples run.

Every ``::: name`` entry must be importable under the name it is documented by, have a
one-line summary and an example, and not be an internal (engine kernels, numba helpers,
the report and the command line). Each entry's examples run as doctests in a fresh
folder whose ``report/store`` is the session's quick store (tests/conftest.py), the
store ``kinetrack reproduce --out report --quick --extended`` writes.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import re
from pathlib import Path

import pytest

API = Path(__file__).parent.parent / "docs" / "api.md"
ENTRIES = re.findall(r"^::: (\S+)$", API.read_text(), re.M)
INTERNAL = ("kinetrack.engine", "kinetrack.models", "kinetrack.report", "kinetrack.cli")


def resolve(name: str):
    """The object a user gets for ``name``: the longest importable module, then attributes."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            target = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attribute in parts[cut:]:
            target = getattr(target, attribute)
        return target
    raise AssertionError(f"{name} cannot be imported")


def test_the_reference_documents_the_public_surface():
    assert len(ENTRIES) == len(set(ENTRIES)) >= 40
    for wanted in (
        "kinetrack.simulate",
        "kinetrack.simulate_run",
        "kinetrack.iterate_run",
        "kinetrack.replay_run",
        "kinetrack.Scenario",
        "kinetrack.make_scenario",
        "kinetrack.studies.run_study",
        "kinetrack.replay.tracks.read_tracks",
        "kinetrack.replay.tracks.write_tracks",
        "kinetrack.replay.bags.write_bag",
        "kinetrack.animation.simulation.animate",
    ):
        assert wanted in ENTRIES, wanted
    for name in ENTRIES:
        assert not name.startswith(INTERNAL), f"{name} is an internal"
        assert "Dispatcher" not in type(resolve(name)).__name__, f"{name} is a numba kernel"


@pytest.mark.parametrize("name", ENTRIES)
def test_entry_has_a_summary_and_an_example(name):
    text = inspect.getdoc(resolve(name)) or ""
    summary = text.splitlines()[0] if text else ""
    assert summary.strip(), f"{name}: no one-line summary"
    assert "\nExamples\n--------\n" in text and ">>> " in text, f"{name}: no example"


@pytest.mark.parametrize("name", ENTRIES)
def test_examples_run(name, tmp_path, monkeypatch, request):
    if "report/store" in (inspect.getdoc(resolve(name)) or ""):
        store = request.getfixturevalue("quick_extended_report") / "store"
        (tmp_path / "report").mkdir()
        (tmp_path / "report" / "store").symlink_to(store)  # read only
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    finder = doctest.DocTestFinder(recurse=False)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    found = finder.find(resolve(name), name, globs={})
    assert found and any(test.examples for test in found), f"{name}: no doctest"
    report: list[str] = []
    for test in found:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
