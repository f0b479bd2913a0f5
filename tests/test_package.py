"""What ships and what the command line costs: one version, a light ``--version``, flags
for the map fields, and documentation that names the studies ``study list`` lists."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import kinetrack
from kinetrack.config import FIELD_NAMES, FILE_ONLY_FIELDS, FLAG_FIELDS, make_scenario

ROOT = Path(__file__).parent.parent
HEAVY = (
    *("numba", "scipy", "pandas", "sklearn", "matplotlib", "kinetrack.engine"),
    *("kinetrack.maps.bundled", "kinetrack.maps.grid", "kinetrack.maps.files"),
)


def imported_distributions() -> dict[str, set[str]]:
    """The distributions that provide the top-level modules ``src/kinetrack`` imports
    (outside the standard library), each with the modules it provides."""
    providers = importlib.metadata.packages_distributions()
    found: dict[str, set[str]] = {}
    for path in (ROOT / "src" / "kinetrack").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top in sys.stdlib_module_names or top == "kinetrack":
                    continue
                assert top in providers, f"{path.name} imports {top}, which nothing installed"
                for dist in providers[top]:
                    found.setdefault(canonical(dist), set()).add(top)
    return found


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_every_module_the_package_imports_is_a_declared_dependency():
    """.ci/run installs the wheel over the set-up's environment, so this is where a
    runtime import that only the test extras bring (or a dependency's dependency) shows."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {canonical(re.split(r"[<>=!~;\[ ]", spec)[0]) for spec in project["dependencies"]}
    imported = imported_distributions()
    assert {"numpy", "numba", "pillow", "pyyaml", "scikit-learn"} <= set(imported)
    missing = {dist: sorted(modules) for dist, modules in imported.items() if dist not in declared}
    assert not missing, f"imported but not in [project] dependencies: {missing}"


def test_one_version_from_one_place(cli):
    code, out, _ = cli("--version")
    assert code == 0 and out.split()[-1] == kinetrack.__version__
    assert importlib.metadata.version("kinetrack") == kinetrack.__version__
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert f"## [{kinetrack.__version__}]" in (ROOT / "CHANGELOG.md").read_text()


@pytest.mark.parametrize("args", [["--version"], ["--help"], ["study", "--help"]])
def test_the_command_line_loads_no_engine_it_does_not_need(args):
    """What a command imports is checked, not timed: the timing is in benchmarks/."""
    code = (
        "import sys\nfrom kinetrack.cli import main\n"
        f"try:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} "
        f"or m.startswith({HEAVY!r})))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_a_complete_store_is_reused_without_loading_the_engine(tmp_path):
    """A second ``run_study`` into a complete store (a report made again) checks memory and
    plans no task: numba and the compiled kernels stay unloaded in that process."""
    code = (
        "import sys\nfrom kinetrack.studies import make_study, run_study\n"
        "study = make_study({'name': 'tiny', 'seed': 1, 'replicates': 1, "
        "'protocols': ['none'], 'base': {'duration': 5.0}, 'grid': {'n_robots': [10, 20]}})\n"
        f"table = run_study(study, {str(tmp_path / 'store')!r}, workers=1, progress=False)\n"
        "print(len(table), sorted(m for m in sys.modules if m == 'numba' "
        "or m.startswith(('numba.', 'kinetrack.engine.kernels', 'kinetrack.engine.simulate'))))"
    )
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split()[0] == "2" and "'numba'" in first.stdout  # it simulated
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip().splitlines()[-1] == "2 []"


def test_every_field_has_a_flag_or_is_a_list_from_a_file(cli):
    assert set(FLAG_FIELDS) | set(FILE_ONLY_FIELDS) == set(FIELD_NAMES)
    assert not set(FLAG_FIELDS) & set(FILE_ONLY_FIELDS)
    _, help_text, _ = cli("run", "--help")
    for name in FLAG_FIELDS:
        assert f"--{name.replace('_', '-')}" in help_text, name
    readme = (ROOT / "README.md").read_text()
    sentence = re.search(r"Every scenario field has a flag.*?config file", readme, re.S)
    assert sentence and all(f"`{name}`" in sentence.group(0) for name in FILE_ONLY_FIELDS)


def test_map_flags_give_the_config_file_scenario(cli, tmp_path):
    config = tmp_path / "cave.toml"
    config.write_text('map_name = "cave"\nmap_seed = 3\nline_of_sight = true\nn_robots = 12\n')
    args = ["run", "--json", "--replicates", "1", "--duration", "5"]
    code, by_file, _ = cli(*args, "--config", config)
    assert code == 0
    flags = ["--map-name", "cave", "--map-seed", "3", "--line-of-sight", "--n-robots", "12"]
    code, by_flags, _ = cli(*args, *flags)
    assert code == 0 and by_flags == by_file
    assert '"map_name": "cave"' in by_flags and '"line_of_sight": true' in by_flags
    code, _, err = cli("run", "--map-name", "caev")
    assert code == 2 and "did you mean 'cave'" in err and err.count("\n") == 1
    code, _, err = cli("run", "--config", config, "--no-line-of-sight", "--json", "--duration", "1")
    assert code == 0


def test_a_map_file_flag_sets_the_arena(cli, tmp_path):
    import numpy as np

    cells = np.zeros((40, 40), dtype=np.uint8)
    cells[:, 20] = 1
    cells[18:22, 20] = 0  # a door
    np.save(tmp_path / "wall.npy", cells)
    scenario = make_scenario(map_file=str(tmp_path / "wall.npy"), map_resolution=2.5)
    assert scenario.arena_side == 100.0
    code, out, _ = cli(
        "run", "--json", "--replicates", "1", "--duration", "2",
        "--map-file", tmp_path / "wall.npy", "--map-resolution", "2.5",
    )  # fmt: skip
    assert code == 0 and '"arena_side": 100.0' in out


def test_the_docs_name_the_studies_that_study_list_lists(cli):
    code, out, _ = cli("study", "list")
    assert code == 0
    listed = [line.split()[0] for line in out.splitlines() if line.strip()]
    model = (ROOT / "docs" / "model.md").read_text()
    sections = model[model.index("## 10. Studies") : model.index("## 11.")]
    sections += model[model.index("### The studies") : model.index("### The analyses")]
    documented = re.findall(r"^- `([a-z-]+)`:", sections, re.M)
    assert sorted(documented) == sorted(listed)
    for line in out.splitlines():
        assert "MODEL.md" not in line and "tools/" not in line, line
        assert re.search(r"docs/model\.md section \d+", line), line
    from kinetrack.studies.catalog import EXTENDED_STUDIES

    page = (ROOT / "docs" / "howto" / "beyond-the-paper.md").read_text()
    count = re.search(r"^(\w+) bundled studies go past", page, re.M).group(1)
    numbers = {"Five": 5, "Six": 6, "Seven": 7, "Eight": 8}
    assert numbers[count] == len(EXTENDED_STUDIES)
    for name in EXTENDED_STUDIES:
        assert f"`{name}`" in page, name


@pytest.mark.parametrize("console", [True, False])
def test_the_console_script_skips_the_last_collection_a_caller_keeps_its_own(console):
    """At the console script's end the heap is frozen, so the interpreter's last
    collection need not walk it; ``main(argv)`` called from Python leaves the collector
    as it was."""
    call = "sys.argv = ['kinetrack', '--version']; main()" if console else "main(['--version'])"
    code = (
        "import atexit, gc, sys\nfrom kinetrack.cli import main\n"
        "atexit.register(lambda: print('frozen', gc.get_freeze_count() > 0))\n" + call
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == f"frozen {console}"
