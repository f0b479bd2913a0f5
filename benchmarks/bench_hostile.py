"""How long each hostile input takes to be answered: ``python benchmarks/bench_hostile.py``.

Every case of the reliability round (alias bombs, deep nesting, image bombs, maps too
fine for memory, memory limits, planted links, odd map grids) runs as the command line
a user would type, in a fresh folder, and must end in one line with exit status 2 in
under 5 s (start-up included). Prints a table and exits 1 if a case misses.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from _common import kinetrack_exe

LIMIT_S = 5.0
BOMB = "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefg", "bcdefgh", strict=True)
)
BOMB = "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + BOMB
STUDY = 'name = "tiny"\nreplicates = 2\n[base]\nduration = 5.0\nn_robots = 6\n'


def prepare(folder: Path) -> dict[str, tuple[list[str], dict[str, str]]]:
    """The cases: name -> (arguments, extra environment)."""
    from PIL import Image

    (folder / "bomb_robots.yaml").write_text(BOMB + "n_robots: *h\n")
    (folder / "bomb_groups.yaml").write_text(BOMB + "groups: *h\n")
    (folder / "bomb_key.yaml").write_text(BOMB + "bogus: *h\n")
    (folder / "deep.toml").write_text("n_robots = " + "[" * 5000 + "1" + "]" * 5000 + "\n")
    (folder / "deep.json").write_text('{"n_robots": ' + "[" * 5000 + "1" + "]" * 5000 + "}")
    Image.new("1", (9000, 9000), 1).save(folder / "huge.png")
    (folder / "huge.yaml").write_text("image: huge.png\nresolution: 0.01\n")
    (folder / "log.csv").write_text("t,id,x,y\n0,r,1,1\n1,r,2,1\n0,t,3,1\n1,t,4,1\n")
    (folder / "fine.toml").write_text("obstacles = [[10, 10, 20, 20]]\nmap_resolution = 1e-4\n")
    (folder / "odd.toml").write_text("obstacles = [[10, 10, 20, 20]]\nmap_resolution = 33\n")
    (folder / "tiny.toml").write_text(STUDY)
    (folder / "victim.txt").write_text("precious\n")
    (folder / "store").mkdir()
    (folder / "store" / ".lock").symlink_to(folder / "victim.txt")
    run = ["run", "--duration", "1", "--replicates", "1"]
    return {
        "YAML alias bomb under n_robots": (["run", "--config", "bomb_robots.yaml"], {}),
        "YAML alias bomb under groups": (["run", "--config", "bomb_groups.yaml"], {}),
        "YAML alias bomb under an unknown key": (["run", "--config", "bomb_key.yaml"], {}),
        "TOML nested 5000 deep": (["run", "--config", "deep.toml"], {}),
        "JSON nested 5000 deep": (["run", "--config", "deep.json"], {}),
        "9000 x 9000 PNG map (run)": (["run", "--map-file", "huge.yaml", "--duration", "1"], {}),
        "9000 x 9000 PNG map (tracks --map)": (
            ["tracks", "log.csv", "--target-id", "t", "--map", "huge.yaml"],
            {},
        ),
        "map_resolution 0.0001 m": (["run", "--config", "fine.toml"], {}),
        "map_resolution 33 m on 100 m": (["run", "--config", "odd.toml"], {}),
        "KINETRACK_MEMORY_LIMIT=1e999": (run, {"KINETRACK_MEMORY_LIMIT": "1e999"}),
        "KINETRACK_MEMORY_LIMIT=-1": (run, {"KINETRACK_MEMORY_LIMIT": "-1"}),
        "store .lock a planted link": (
            ["study", "run", "tiny.toml", "--out", "store", "--workers", "1"],
            {},
        ),
    }


def main() -> int:
    exe = str(kinetrack_exe())
    subprocess.run([exe, "run", "--replicates", "1", "--duration", "1"], capture_output=True)
    missed = 0
    print(f"| case | exit | lines on stderr | wall [s] (limit {LIMIT_S:g}) |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        for case, (args, env) in prepare(folder).items():
            started = time.perf_counter()
            done = subprocess.run(
                [exe, *args],
                cwd=folder,
                env={**os.environ, **env},
                capture_output=True,
                text=True,
                timeout=120,
            )
            wall = time.perf_counter() - started
            lines = done.stderr.count("\n")
            ok = done.returncode == 2 and lines == 1 and wall < LIMIT_S
            missed += not ok
            print(f"| {case} | {done.returncode} | {lines} | {wall:.2f}{'' if ok else ' MISS'} |")
        assert (folder / "victim.txt").read_text() == "precious\n"
    print(
        textwrap.dedent(f"""
        {missed} of the cases missed (one line, exit 2, under {LIMIT_S:g} s).
    """).strip()
    )
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
