"""Every code block of the documentation runs, the pictures it shows are the ones its
commands make, and the site builds.

Each page's blocks run in order in a fresh folder: ``python`` blocks as scripts, ``bash``
blocks with this environment's ``kinetrack`` first on PATH, and ``text`` blocks that
show a ``$ command`` are run and their shown output checked. Snippets
(``--8<-- "examples/x.py"``) are expanded first, so every example script runs too. The
set-up block (make a virtual environment, install, test) is what ``.ci/run`` executes on
a clean clone; here its commands are checked to be the same ones instead of installing
kinetrack inside its own test run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from docs_pages import DOCS, IMAGES, PAGES, ROOT, check_pictures, pictures, run, run_blocks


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
    run_blocks(page, tmp_path)
    check_pictures(page, tmp_path)
    if check is not None:
        check()


def test_the_pictures_are_shown_and_distinct():
    shown = [name for page in PAGES for name in pictures(page)]
    assert len(set(shown)) >= 4 and len(shown) == len(set(shown))
    assert sorted(p.name for p in IMAGES.iterdir()) == sorted(shown)  # none left unshown
    assert pictures(DOCS / "index.md")  # getting started shows what the tool draws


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
