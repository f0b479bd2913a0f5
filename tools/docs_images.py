"""Write ``docs/img/`` from the documentation's own commands.

Each page that shows a picture (``![words](img/NAME.png)``) is run block by block in a
fresh folder, exactly as ``tests/test_docs.py`` runs it, and the file NAME its commands
wrote is copied into ``docs/img``. The test then fails whenever a page's commands stop
making the picture it shows, so run this after a change that moves a figure:

    .venv/bin/python tools/docs_images.py            # every page with pictures
    .venv/bin/python tools/docs_images.py index.md   # one page (relative to docs/)
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent.parent / "tests"))

from docs_pages import DOCS, IMAGES, PAGES, made_picture, pictures, run_blocks  # noqa: E402


def main(names: list[str]) -> None:
    pages = [DOCS / n for n in names] if names else [p for p in PAGES if pictures(p)]
    IMAGES.mkdir(exist_ok=True)
    for page in pages:
        start = time.monotonic()
        with tempfile.TemporaryDirectory() as folder:
            run_blocks(page, Path(folder))
            for name in pictures(page):
                made = made_picture(Path(folder), name)
                if made is None:
                    raise SystemExit(f"{page.name}: its commands write no {name}")
                shutil.copyfile(made, IMAGES / name)
        shown = ", ".join(pictures(page))
        print(f"{page.relative_to(DOCS)}: {shown} ({time.monotonic() - start:.0f} s)")
    if not names:
        every = {name for page in PAGES for name in pictures(page)}
        for stale in sorted(p for p in IMAGES.iterdir() if p.name not in every):
            print(f"removed {stale.name}: no page shows it")
            stale.unlink()


if __name__ == "__main__":
    main(sys.argv[1:])
