"""Run a documentation page's code blocks, and check the pictures it shows.

Used by ``tests/test_docs.py`` (every page, every run of the suite) and by
``tools/docs_images.py`` (which writes ``docs/img/`` from the pages' own commands).

A page shows a picture as ``![words](img/NAME.png)`` (``../img/`` from a how-to); NAME
must be a file its commands write, somewhere under the folder they run in. After the
blocks run, the picture they made is compared with the one in ``docs/img``: pixel for
pixel when both were drawn by the same matplotlib, or within a small tolerance when the
versions differ (fonts may be hinted differently). So a page cannot show a picture its
commands no longer make.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
IMAGES = DOCS / "img"
PAGES = sorted(DOCS.rglob("*.md"))
FENCE = re.compile(r"^```(\w+)\n(.*?)^```$", re.M | re.S)
SNIPPET = re.compile(r'^--8<-- "([^"]+)"$', re.M)
PICTURE = re.compile(r"!\[[^\]]*\]\((?:\.\./)*img/([^)\s]+)\)")
SETUP_MARKERS = ("python3 -m venv", "-m pytest")
MEAN_DIFFERENCE = 3.0
"""Largest mean absolute difference (0-255 levels) between a picture made under another
matplotlib and the committed one: hinting moves a few edge pixels by a few levels."""


def blocks(page: Path) -> list[tuple[str, str]]:
    """The page's fenced blocks as (language, body), snippets expanded."""
    text = page.read_text()
    found = []
    for lang, body in FENCE.findall(text):
        body = SNIPPET.sub(lambda m: (ROOT / m.group(1)).read_text().rstrip("\n"), body)
        found.append((lang, body))
    return found


def pictures(page: Path) -> list[str]:
    """The names of the pictures the page shows (files of ``docs/img``)."""
    return PICTURE.findall(page.read_text())


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    return env


def run(command: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        command, cwd=cwd, env=environment(), capture_output=True, text=True, timeout=timeout
    )


def check_setup(body: str) -> None:
    """Each command of the set-up block is a line of ``.ci/run``, word for word."""
    lines = {" ".join(line.split()) for line in (ROOT / ".ci" / "run").read_text().splitlines()}
    for line in body.splitlines():
        for command in line.split("&&"):
            if command.strip():
                assert " ".join(command.split()) in lines, command


def run_blocks(page: Path, folder: Path) -> None:
    """Run every block of ``page`` in ``folder``, in order (AssertionError on failure):
    ``bash`` blocks as scripts, ``python`` blocks as files, ``text`` blocks that show a
    ``$ command`` run and their shown lines checked; the set-up block is compared with
    ``.ci/run`` instead of run."""
    for number, (lang, body) in enumerate(blocks(page)):
        where = f"{page.name} block {number} ({lang})"
        if lang == "bash" and any(marker in body for marker in SETUP_MARKERS):
            check_setup(body)
        elif lang == "bash":
            done = run(["bash", "-euo", "pipefail", "-c", body], folder)
            assert done.returncode == 0, f"{where}:\n{body}\n{done.stdout}\n{done.stderr}"
        elif lang == "python":
            script = folder / f"block_{number}.py"
            script.write_text(body)
            done = run([sys.executable, script.name], folder)
            assert done.returncode == 0, f"{where}:\n{done.stdout}\n{done.stderr}"
        elif lang == "text" and body.startswith("$ "):
            command, *shown = body.splitlines()
            done = run(shlex.split(command[2:]), folder)
            output = done.stdout + done.stderr
            for line in shown:
                assert line in output, f"{where}: {line!r} not in {output!r}"
        else:
            raise AssertionError(f"{where}: a {lang} block the docs test cannot run")


def made_picture(folder: Path, name: str) -> Path | None:
    """The file called ``name`` that a page's commands wrote under ``folder``."""
    found = sorted(folder.rglob(name))
    return found[0] if found else None


def _drawn_by(path: Path) -> str:
    from PIL import Image

    with Image.open(path) as image:
        return str(image.info.get("Software", ""))


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.int16)


def picture_difference(made: Path, committed: Path) -> str | None:
    """Why ``made`` is not the picture ``committed`` shows, or None when it is."""
    new, old = _pixels(made), _pixels(committed)
    if new.shape != old.shape:
        return f"size {new.shape[1]}x{new.shape[0]}, the page shows {old.shape[1]}x{old.shape[0]}"
    if _drawn_by(made) == _drawn_by(committed):
        changed = int(np.any(new != old, axis=-1).sum())
        return f"{changed} pixels differ" if changed else None
    mean = float(np.abs(new - old).mean())
    return f"mean difference {mean:.2f} levels" if mean > MEAN_DIFFERENCE else None


def check_pictures(page: Path, folder: Path) -> None:
    """Every picture the page shows was made by its commands and is the committed one."""
    for name in pictures(page):
        made = made_picture(folder, name)
        assert made is not None, f"{page.name} shows img/{name}, which its commands do not write"
        committed = IMAGES / name
        assert committed.exists(), f"{page.name} shows img/{name}: run tools/docs_images.py"
        difference = picture_difference(made, committed)
        assert difference is None, (
            f"{page.name}: img/{name} is stale ({difference}); run python tools/docs_images.py"
        )
