"""The package's layers, as the README's "Layout" lists them: every import inside
``src/kinetrack`` (module level or inside a function, type-checking ones included) points
to the same layer or one above it, never below. Read from the source with ``ast``."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
SOURCE = ROOT / "src" / "kinetrack"


def readme_layers() -> dict[str, int]:
    """Top-level module or package -> its layer number, from the README's numbered list
    (each item names its modules in backticks: ``theory.py``, ``maps/``)."""
    text = ROOT.joinpath("README.md").read_text()
    layout = text.split("## Layout", 1)[1].split("`tests/`", 1)[0]
    layers = {}
    for number, item in re.findall(r"^(\d+)\. (.*?)(?=^\d+\. |\Z)", layout, re.M | re.S):
        for name in re.findall(r"`([A-Za-z_]+)(?:\.py|/)`", item):
            layers.setdefault(name, int(number))
    return layers


def imports_of(path: Path) -> list[tuple[int, list[str]]]:
    """(line, target as a dotted path below ``kinetrack``) of every kinetrack import."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            if parts[0] == "kinetrack":
                targets = [parts[1:]] if len(parts) > 1 else [[a.name] for a in node.names]
                found += [(node.lineno, t) for t in targets]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "kinetrack":
                    found.append((node.lineno, parts[1:]))
    return found


def upward_imports(layers: dict[str, int], source: Path = SOURCE) -> list[str]:
    """Every import that points to a lower layer, or to a module the README does not
    place, as ``file:line: a (layer i) imports b (layer j)``."""
    wrong = []
    for path in sorted(source.rglob("*.py")):
        parts = path.relative_to(source).with_suffix("").parts
        if parts == ("__init__",):
            continue  # the package root names everything, lazily: it sits above all
        own = layers.get(parts[0])
        if own is None:
            wrong.append(f"{path}: {parts[0]} has no layer in the README")
            continue
        for line, target in imports_of(path):
            theirs = layers.get(target[0]) if target else None
            if theirs is None:
                wrong.append(f"{path}:{line}: imports {'.'.join(target) or 'kinetrack'} (no layer)")
            elif theirs > own:
                wrong.append(
                    f"{path}:{line}: {parts[0]} (layer {own}) imports {target[0]} (layer {theirs})"
                )
    return wrong


def test_the_readme_places_every_module():
    layers = readme_layers()
    assert layers["_version"] == 1 and layers["engine"] == 2 and layers["cli"] == 9
    top = {p.stem if p.is_file() else p.name for p in SOURCE.iterdir()}
    top = {n for n in top if not n.startswith("__") and n not in ("data",)}
    assert top - set(layers) == set(), "modules the README's layout leaves out"


def test_no_import_points_down_the_layers():
    assert upward_imports(readme_layers()) == []


@pytest.mark.parametrize(
    ("where", "line"),
    [
        ("studies/planted.py", "from kinetrack.analysis.tables import condition_means\n"),
        ("config_planted.py", "def f():\n    from kinetrack.engine import simulate\n"),
        ("theory_planted.py", "import kinetrack.cli\n"),
    ],
)
def test_a_planted_downward_import_is_caught(tmp_path, where, line):
    """The check itself can fail: a copy of the package with one import that points
    down (at module level or inside a function) is refused, naming the file."""
    import shutil

    copy = tmp_path / "kinetrack"
    shutil.copytree(SOURCE, copy, ignore=shutil.ignore_patterns("__pycache__", "data"))
    layers = readme_layers() | {"config_planted": 1, "theory_planted": 1}
    (copy / where).write_text(line)
    wrong = upward_imports(layers, copy)
    assert len(wrong) == 1 and where.split("/")[-1] in wrong[0]
