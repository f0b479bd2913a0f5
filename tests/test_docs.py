"""Every code block of the documentation runs, and the site builds.

Each page's blocks run in order in a fresh folder: ``python`` blocks as scripts, ``bash``
blocks with this environment's ``kinetrack`` first on PATH, and ``text`` blocks that
show a ``$ command`` are run and their shown output checked. Snippets
(``--8<-- "examples/x.py"``) are expanded first, so every example script runs too. The
set-up block (make a virtual environment, install, test) is what ``.ci/run`` executes on
a clean clone; here its commands are checked to be the same ones instead of installing
kinetrack inside its own test run.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)
SNIPPET = re.compile(r'^--8<-- "([^"]+)"$', re.M)
SETUP_MARKERS = ("python3 -m venv", "-m pytest")


def blocks(page: Path) -> list[tuple[str, str]]:
    text = page.read_text()
    found = []
    for lang, body in FENCE.findall(text):
        body = SNIPPET.sub(lambda m: (ROOT / m.group(1)).read_text().rstrip("\n"), body)
        found.append((lang, body))
    return found


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    return env


def run(command: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    done = subprocess.run(
        command, cwd=cwd, env=environment(), capture_output=True, text=True, timeout=timeout
    )
    return done


def check_setup(body: str) -> None:
    """Each command of the set-up block is a line of ``.ci/run``, word for word."""
    lines = {" ".join(line.split()) for line in (ROOT / ".ci" / "run").read_text().splitlines()}
    for line in body.splitlines():
        for command in line.split("&&"):
            if command.strip():
                assert " ".join(command.split()) in lines, command


def part_files(store: Path) -> set[Path]:
    return set(store.glob("*/parts/*.parquet"))


def seed_report_store(request, folder: Path):
    """Give ``folder/report`` the session's quick store (tests/conftest.py), so the page's
    ``reproduce`` command resumes it: it runs every analysis and figure, and the
    simulations, already run once this session, are not run again. Returns the check
    made after the page ran: the resume reused every run (no part file was added)."""
    import shutil

    from kinetrack.report import MARKER

    source = request.getfixturevalue("quick_extended_report")
    store = folder / "report" / "store"
    shutil.copytree(source / "store", store)
    shutil.copy(source / MARKER, folder / "report" / MARKER)
    before = part_files(store)

    def check() -> None:
        assert before and part_files(store) == before, "reproduce ran finished runs again"

    return check


SEEDED = {"howto/reproduce.md": seed_report_store}
"""Pages whose folder starts with work this session has already done."""


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(DOCS)) for p in PAGES])
def test_every_code_block_runs(page, tmp_path, request):
    seed = SEEDED.get(str(page.relative_to(DOCS)))
    check = seed(request, tmp_path) if seed is not None else None
    for number, (lang, body) in enumerate(blocks(page)):
        where = f"{page.name} block {number} ({lang})"
        if lang == "bash" and any(marker in body for marker in SETUP_MARKERS):
            check_setup(body)
        elif lang == "bash":
            done = run(["bash", "-euo", "pipefail", "-c", body], tmp_path)
            assert done.returncode == 0, f"{where}:\n{body}\n{done.stdout}\n{done.stderr}"
        elif lang == "python":
            script = tmp_path / f"block_{number}.py"
            script.write_text(body)
            done = run([sys.executable, script.name], tmp_path)
            assert done.returncode == 0, f"{where}:\n{done.stdout}\n{done.stderr}"
        elif lang == "text" and body.startswith("$ "):
            command, *shown = body.splitlines()
            done = run(shlex.split(command[2:]), tmp_path)
            output = done.stdout + done.stderr
            for line in shown:
                assert line in output, f"{where}: {line!r} not in {output!r}"
        else:
            raise AssertionError(f"{where}: a {lang} block the docs test cannot run")
    if check is not None:
        check()


def test_every_example_is_in_the_docs():
    included = "".join(page.read_text() for page in PAGES)
    for example in sorted((ROOT / "examples").glob("*.py")):
        assert f'--8<-- "examples/{example.name}"' in included, example.name


def test_the_site_builds_strictly(tmp_path):
    done = run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "-f",
            str(ROOT / "mkdocs.yml"),
            "-d",
            str(tmp_path / "site"),
        ],
        ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "site" / "cli" / "index.html").exists()
