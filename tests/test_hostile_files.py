"""Hostile files and folders: planted links, odd map grids, bombs, and the answers that
must be one line (docs/promises.md).

Each case runs the command line in-process and checks one line on stderr, exit status 2,
and that no byte outside the named output changed. Work is bounded: tiny studies and
short runs, and every refusal comes before the work.
"""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from kinetrack.config import ConfigError, make_scenario

TINY = textwrap.dedent("""
    name = "tiny"
    seed = 1
    replicates = 2
    [base]
    duration = 5.0
    n_robots = 6
    [grid]
    comm_radius = [5.0, 10.0]
""")


def fingerprint(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (not following links) and a hash of its bytes."""
    out = {}
    for root, _, files in os.walk(folder):
        for name in files:
            path = Path(root) / name
            if not path.is_symlink():
                out[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def one_line_refusal(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


@pytest.fixture
def tiny_study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture
def victim(tmp_path):
    """A folder outside every --out, with a file that must keep its bytes."""
    folder = tmp_path / "victim"
    folder.mkdir()
    (folder / "precious.txt").write_text("do not touch\n")
    return folder


# ---- no write follows a planted link ------------------------------------------------------
PLANTS = {
    ".lock file": lambda out, victim: (out / ".lock").symlink_to(victim / "precious.txt"),
    "parts folder": lambda out, victim: (out / "parts").symlink_to(victim),
    "study.json": lambda out, victim: (out / "study.json").symlink_to(victim / "precious.txt"),
    "journal": lambda out, victim: (out / ".journal").symlink_to(victim / "precious.txt"),
}


@pytest.mark.parametrize("kind", sorted(PLANTS))
def test_a_planted_link_in_a_store_is_refused(kind, tmp_path, tiny_study, victim, cli):
    out = tmp_path / "out"
    out.mkdir()
    PLANTS[kind](out, victim)
    before = fingerprint(victim)
    code, _, err = cli("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    one_line_refusal(code, err, "--out", "symbolic link")
    assert fingerprint(victim) == before
    assert not (victim / "part-000000.parquet").exists()


def test_a_link_planted_in_a_finished_store_is_refused_on_resume(tmp_path, tiny_study, victim, cli):
    out = tmp_path / "out"
    args = ("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    assert cli(*args)[0] == 0
    (out / "results.parquet").unlink()
    (out / "results.parquet").symlink_to(victim / "precious.txt")
    before = fingerprint(victim)
    code, _, err = cli(*args)
    one_line_refusal(code, err, "results.parquet", "symbolic link")
    assert fingerprint(victim) == before


def test_the_out_folder_itself_as_a_link_is_refused(tmp_path, tiny_study, victim, cli):
    out = tmp_path / "out"
    out.symlink_to(victim)
    before = fingerprint(victim)
    code, _, err = cli("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    one_line_refusal(code, err, "symbolic link")
    assert fingerprint(victim) == before


def test_a_link_above_the_named_folder_is_followed(tmp_path, tiny_study, cli):
    """The path the user gave may pass through a link (``/tmp`` on macOS): the store
    lands where that path leads, and a link inside it is still refused."""
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "via").symlink_to(real)
    out = tmp_path / "via" / "out"
    code, _, err = cli("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    assert code == 0, err
    assert (real / "out" / "results.parquet").is_file()
    (real / "out" / "results.parquet").unlink()
    (real / "out" / "results.parquet").symlink_to(tiny_study)
    code, _, err = cli("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    one_line_refusal(code, err, "results.parquet", "symbolic link")


def test_series_and_plot_never_write_through_a_link(tmp_path, victim, cli):
    series = tmp_path / "series.csv"
    series.symlink_to(victim / "precious.txt")
    before = fingerprint(victim)
    code, _, err = cli("run", "--replicates", "1", "--duration", "2", "--series", series)
    one_line_refusal(code, err, "--series", "symbolic link")
    plot = tmp_path / "map.png"
    plot.symlink_to(victim / "precious.txt")
    code, _, err = cli("diagnose", "--plot", plot)
    one_line_refusal(code, err, "--plot", "symbolic link")
    assert fingerprint(victim) == before


def test_a_planted_temporary_name_is_never_opened(tmp_path, victim, cli):
    """The old fixed name ``series.csv.part`` was a link target; temporary names are now
    unpredictable and created exclusively, so a planted one is simply not used."""
    (tmp_path / "series.csv.part").symlink_to(victim / "precious.txt")
    before = fingerprint(victim)
    code, _, err = cli(
        "run", "--replicates", "1", "--duration", "2", "--series", tmp_path / "series.csv"
    )
    assert code == 0, err
    assert fingerprint(victim) == before
    assert (tmp_path / "series.csv").read_text().startswith("replicate,")


def test_a_report_folder_holding_a_link_is_refused(tmp_path, victim, cli):
    out = tmp_path / "report"
    out.mkdir()
    (out / ".kinetrack-report").write_text("written by kinetrack (report)\n")
    (out / "figures").symlink_to(victim)
    before = fingerprint(victim)
    code, _, err = cli("reproduce", "--out", out, "--quick", "--quiet")
    one_line_refusal(code, err, "figures", "symbolic link")
    assert fingerprint(victim) == before


def test_only_what_kinetrack_wrote_is_removed(tmp_path, tiny_study, cli):
    out = tmp_path / "out"
    args = ("study", "run", tiny_study, "--out", out, "--workers", "1", "--quiet")
    assert cli(*args)[0] == 0
    mine = {out / "notes.tmp": b"mine", out / "parts" / "draft.tmp": b"also mine"}
    for path, data in mine.items():
        path.write_bytes(data)
    assert cli(*args)[0] == 0
    assert all(path.read_bytes() == data for path, data in mine.items())


# ---- a map grid that is the arena ---------------------------------------------------------
@pytest.mark.parametrize("resolution", [0.7, 33.0, 3.0, 0.3, 150.0])
def test_a_resolution_that_does_not_divide_the_arena_is_refused(resolution):
    with pytest.raises(ConfigError, match="map_resolution must divide arena_side 100 m") as info:
        make_scenario(obstacles=[[10, 10, 20, 20]], map_resolution=resolution)
    text = str(info.value)
    assert "\n" not in text and "the nearest that do" in text
    from kinetrack.maps.grid import whole_cells

    for size in [float(s.split(" m (")[0]) for s in text.split("do: ")[1].split(" and ")]:
        assert whole_cells(100.0, size) * size == pytest.approx(100.0)  # as suggested


@pytest.mark.parametrize("resolution", [0.5, 2.0, 25.0, 100.0 / 3.0, 100.0 / 7.0])
def test_a_grid_that_divides_the_arena_is_the_arena(resolution):
    sc = make_scenario(obstacles=[[10, 10, 20, 20]], map_resolution=resolution)
    grid = sc.occupancy
    assert grid.extent == pytest.approx((100.0, 100.0))
    assert grid.free_area <= sc.area and sc.d_max <= math.sqrt(2) * 100.0 + 1e-9


def peak_bytes(action) -> int:
    """Peak Python-tracked allocation (numpy arrays included) while ``action`` runs: a
    refusal made before the work allocates next to nothing, however large the request.
    (How long each case takes is in benchmarks/bench_hostile.py, not in a timed test.)"""
    tracemalloc.start()
    try:
        action()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_map_too_fine_for_memory_is_refused_before_it_is_built():
    def build():
        with pytest.raises(ConfigError, match="cells, more than"):
            make_scenario(obstacles=[[10, 10, 20, 20]], map_resolution=1e-4)

    assert peak_bytes(build) < 32 << 20


# ---- bounded work before validation -------------------------------------------------------
BOMB = textwrap.dedent("""
    a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]
    b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
    c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
    d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
    e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
    f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
    g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
    h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
""")


@pytest.mark.parametrize("key", ["n_robots", "groups", "bogus"])
def test_a_yaml_alias_bomb_is_refused_at_once(key, tmp_path, cli):
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB + f"{key}: *h\n")  # 43 million values once expanded
    cli("run", "--config", path)  # first, untraced: the modules it imports are not counted
    answers = []
    assert peak_bytes(lambda: answers.append(cli("run", "--config", path))) < 32 << 20
    code, _, err = answers[0]
    one_line_refusal(code, err, "bomb.yaml", "aliases")


@pytest.mark.parametrize("suffix", [".toml", ".json", ".yaml"])
def test_deep_nesting_is_refused(suffix, tmp_path, cli):
    depth = 5000
    if suffix == ".toml":
        text = "n_robots = " + "[" * depth + "1" + "]" * depth + "\n"
    elif suffix == ".json":
        text = '{"n_robots": ' + "[" * depth + "1" + "]" * depth + "}"
    else:
        text = "n_robots: " + "[" * depth + "1" + "]" * depth + "\n"
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    code, _, err = cli("run", "--config", path)
    one_line_refusal(code, err, f"deep{suffix}", "nest")


def test_a_png_bomb_is_refused_from_its_header(tmp_path, cli, monkeypatch):
    from PIL import Image

    Image.new("1", (9000, 9000), 1).save(tmp_path / "huge.png")  # 81 M cells, a small file
    (tmp_path / "huge.yaml").write_text("image: huge.png\nresolution: 0.01\n")

    def never(*args, **kwargs):
        raise AssertionError("the image was decoded")

    monkeypatch.setattr(Image.Image, "convert", never)
    monkeypatch.setattr(Image.Image, "load", never)
    code, _, err = cli("run", "--map-file", tmp_path / "huge.yaml", "--duration", "1")
    one_line_refusal(code, err, "huge.yaml", "cells")
    log = tmp_path / "log.csv"
    log.write_text("t,id,x,y\n0,r,1,1\n1,r,2,1\n0,t,3,1\n1,t,4,1\n")
    code, _, err = cli("tracks", log, "--target-id", "t", "--map", tmp_path / "huge.yaml")
    one_line_refusal(code, err, "huge.yaml", "cells")


@pytest.mark.parametrize("value", ["1e999", "-1", "0", "lots", "nan"])
def test_the_memory_limit_must_be_a_finite_positive_size(value, cli, monkeypatch):
    monkeypatch.setenv("KINETRACK_MEMORY_LIMIT", value)
    code, _, err = cli("run", "--replicates", "1", "--duration", "1")
    one_line_refusal(code, err, "KINETRACK_MEMORY_LIMIT must be a finite, positive")


def test_the_estimate_respects_ulimit_v(tmp_path):
    """Under ``ulimit -v 8G`` a run estimated at ~16 GiB is refused, not crashed into."""
    code = textwrap.dedent("""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))
        from kinetrack.cli import main
        main(["run", "--n-robots", "30000000", "--duration", "1", "--replicates", "1"])
    """)
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert done.returncode == 2, done.stderr
    assert "memory" in done.stderr and done.stderr.count("\n") == 1


def test_a_gif_of_a_million_frames_is_refused_by_its_frames(tmp_path, cli):
    code, _, err = cli("animate", "--out", tmp_path / "a.gif", "--every", "1", "--duration",
                       "100000", "--n-robots", "2")  # fmt: skip
    one_line_refusal(code, err, "the animation (1000000 frames) needs about", "an .mp4")
    assert not list(tmp_path.iterdir())


def test_running_out_of_memory_mid_command_is_one_line(tmp_path, cli, monkeypatch):
    """What no estimate foresaw still ends in one line and status 2, not a traceback."""
    import kinetrack.engine.simulate as simulate

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(simulate, "simulate", exhausted)
    code, _, err = cli("run", "--replicates", "1", "--duration", "1")
    one_line_refusal(code, err, "error: out of memory")


# ---- one line, not a traceback; no silently ignored option --------------------------------
def bag(tmp_path: Path, name: str, **kwargs) -> Path:
    from kinetrack.replay.bags import write_bag

    t = np.arange(0.0, 20.0, 0.5)
    line = np.column_stack([10 + t, np.full_like(t, 50.0)])
    positions = {"/robot1/odom": line, "/robot2/odom": line + 5.0, "/target/odom": line + 2.0}
    return write_bag(tmp_path / name, (t * 1e9).astype(np.int64), positions, **kwargs)


def test_a_bag_whose_topics_hold_no_messages(tmp_path, cli):
    from kinetrack.replay.bags import write_bag

    empty = write_bag(tmp_path / "empty.bag", np.zeros(0, np.int64), {
        "/robot1/odom": np.zeros((0, 2)), "/target/odom": np.zeros((0, 2))
    }, storage="ros1")  # fmt: skip
    code, _, err = cli("tracks", empty, "--robots", "/robot*/odom", "--target", "/target/odom")
    one_line_refusal(code, err, "hold no messages")


@pytest.mark.parametrize("storage", ["ros1", "sqlite3", "mcap"])
def test_backward_header_stamps_are_refused_as_in_a_csv(storage, tmp_path, cli):
    t = (np.arange(0.0, 20.0, 0.5) * 1e9).astype(np.int64)
    backwards = t.copy()
    backwards[10:12] = backwards[10:12][::-1]
    name = "team.bag" if storage == "ros1" else f"team-{storage}"
    path = bag(tmp_path, name, storage=storage, stamps_ns={"/robot1/odom": backwards})
    code, _, err = cli("tracks", path, "--robots", "/robot*/odom", "--target", "/target/odom")
    one_line_refusal(code, err, "time must increase", "/robot1/odom")
    csv = tmp_path / "team.csv"
    rows = ["t,id,x,y"] + [f"{s / 1e9},r1,{10 + k},50" for k, s in enumerate(backwards)]
    rows += [f"{s / 1e9},target,{12 + k},52" for k, s in enumerate(t)]
    csv.write_text("\n".join(rows) + "\n")
    code, _, err = cli("tracks", csv, "--target-id", "target")
    one_line_refusal(code, err, "time must increase")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("image: 5\nresolution: 0.5\n", "image must be the image file's name"),
        ("image: [a, b]\nresolution: 0.5\n", "image must be the image file's name"),
        ("image: room.png\nresolution: 0.5\nnegate: maybe\n", "negate must be 0 or 1"),
        ("image: room.png\nresolution: 0.5\nnegate: 2\n", "negate must be 0 or 1"),
        ("image: room.png\nresolution: 0.5\nmode: raw\n", "mode must be one of 'trinary'"),
        ("image: room.png\nresolution: 0.5\nmode: [1]\n", "mode must be one of 'trinary'"),
    ],
)
def test_map_yaml_refusals(text, needle, tmp_path, cli):
    from PIL import Image

    Image.new("L", (20, 20), 255).save(tmp_path / "room.png")
    (tmp_path / "room.yaml").write_text(text)
    code, _, err = cli("run", "--map-file", tmp_path / "room.yaml", "--duration", "1")
    one_line_refusal(code, err, needle)


def test_a_yaml_1_1_exponent_reads_as_a_number(tmp_path):
    from PIL import Image

    Image.new("L", (20, 20), 255).save(tmp_path / "room.png")
    (tmp_path / "room.yaml").write_text("image: room.png\nresolution: 5e-1\n")
    assert make_scenario(map_file=str(tmp_path / "room.yaml")).arena_side == 10.0


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ({"line_of_sight": True}, "line_of_sight needs a map"),
        ({"rendezvous_point": [20.0, 20.0]}, "rendezvous_point needs robots that meet"),
        ({"obstacles": [[1, 2, 3]]}, "obstacles[0] must be 4 numbers"),
    ],
)
def test_options_that_would_do_nothing_are_refused(fields, needle):
    with pytest.raises(ConfigError) as info:
        make_scenario(fields)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_an_empty_scheduler_is_refused(tmp_path, tiny_study, cli):
    code, _, err = cli("study", "run", tiny_study, "--out", tmp_path / "o", "--scheduler", "")
    one_line_refusal(code, err, "--scheduler")
    code, _, err = cli(
        "study", "run", tiny_study, "--out", tmp_path / "o", "--executor", "dask",
        "--scheduler", "",
    )  # fmt: skip
    one_line_refusal(code, err, "--scheduler", "tcp://HOST:PORT")
    assert not (tmp_path / "o").exists()


def test_words_that_are_true(tmp_path, tiny_study, cli):
    code, _, err = cli("analyze", "--out", tmp_path / "r")
    one_line_refusal(code, err, "missing STORE")
    code, _, err = cli("analyze", "x", "--out", tmp_path / "r", "--connected-threshold", "1e9")
    one_line_refusal(code, err, "--connected-threshold must be > 0 and < 1e6")
    store = tmp_path / "store"
    assert cli("study", "run", tiny_study, "--out", store, "--workers", "1", "--quiet")[0] == 0
    code, out, err = cli("analyze", store, "--out", tmp_path / "r")
    assert code == 0, err
    md = (tmp_path / "r" / "report.md").read_text()
    assert "Nothing in this report has a value in the paper" in md
    assert "agrees with the paper" not in md


def test_an_edited_study_json_is_not_reported_complete(tmp_path, tiny_study, cli):
    import json

    store = tmp_path / "store"
    assert cli("study", "run", tiny_study, "--out", store, "--workers", "1", "--quiet")[0] == 0
    saved = json.loads((store / "study.json").read_text())
    saved["study"]["replicates"] = 4  # same row count would not tell: the ids do
    (store / "study.json").write_text(json.dumps(saved))
    code, out, err = cli("analyze", store, "--out", tmp_path / "r")
    assert code == 0, err
    md = (tmp_path / "r" / "report.md").read_text()
    assert "study tiny is incomplete: 4 of 8 runs" in md


def test_a_study_on_a_map_file_does_not_resume_on_an_edited_map(tmp_path, cli):
    """The study's definition holds the map's path, not the map: after the image was
    edited, a resume ran the missing runs on the new map beside runs on the old one."""
    cells = np.full((40, 40), 254, np.uint8)
    cells[15:25, 15:25] = 0
    Image.fromarray(cells).save(tmp_path / "floor.pgm")
    (tmp_path / "floor.yaml").write_text("image: floor.pgm\nresolution: 2.0\norigin: [0, 0, 0]\n")
    study = tmp_path / "onmap.toml"
    study.write_text(
        'name = "onmap"\nreplicates = 2\n[base]\nduration = 4.0\nn_robots = 5\n'
        f'map_file = "{tmp_path / "floor.yaml"}"\n[grid]\ncomm_radius = [5.0, 10.0]\n'
    )
    store = tmp_path / "store"
    assert cli("study", "run", study, "--out", store, "--workers", "1", "--quiet")[0] == 0
    parts = sorted((store / "parts").iterdir())
    original = (tmp_path / "floor.pgm").read_bytes()
    cells[0:8, 0:8] = 0  # a new wall in the image the YAML names
    Image.fromarray(cells).save(tmp_path / "floor.pgm")
    code, _, err = cli("study", "run", study, "--out", store, "--workers", "1", "--quiet")
    assert code == 2 and err.count("\n") == 1
    assert "floor.yaml' no longer holds the map the runs in" in err and "nothing was changed" in err
    assert sorted((store / "parts").iterdir()) == parts
    (tmp_path / "floor.pgm").write_bytes(original)  # the same map again: it resumes
    assert cli("study", "run", study, "--out", store, "--workers", "1", "--quiet")[0] == 0


def test_a_closed_pipe_ends_quietly():
    read, write = os.pipe()
    os.close(read)
    done = subprocess.run(
        [sys.executable, "-c", "from kinetrack.cli import main; main(['study', 'list'])"],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        timeout=60,
    )
    os.close(write)
    assert done.returncode == 141 and done.stderr == ""


def test_a_partial_factorial_store_is_analysed_and_marked(tmp_path, quick_extended_report):
    import shutil

    import pandas as pd

    store = tmp_path / "factorial-quick"
    shutil.copytree(quick_extended_report / "store" / "factorial-quick", store)
    runs = pd.read_parquet(store / "results.parquet")
    (store / "results.parquet").unlink()
    for part in (store / "parts").glob("*.parquet"):
        part.unlink()
    runs.iloc[: len(runs) // 5].to_parquet(store / "parts" / "part-000000.parquet", index=False)
    from kinetrack.analysis.options import AnalysisOptions
    from kinetrack.report import analyze_stores

    # in-process with few resamples: the question is whether it gets through, not the CIs
    analyze_stores([store], tmp_path / "r", options=AnalysisOptions(n_boot=30))
    md = (tmp_path / "r" / "report.md").read_text()
    assert f"{len(runs) // 5} of {len(runs)} runs" in md and "PARTIAL DATA" in md


# ---- hostile map files and stores, drawn ---------------------------------------------------
MAP_VALUES = st.one_of(
    st.sampled_from([None, True, 0, 1, -1, 0.5, "5e-1", "", "x", [], [0, 0, 0], {}, 1e300]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
)
MAP_KEYS = ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"]


@settings(max_examples=60)
@given(values=st.dictionaries(st.sampled_from(MAP_KEYS), MAP_VALUES, max_size=6))
def test_every_map_yaml_gives_a_grid_or_one_line(values, tmp_path_factory):
    import yaml
    from PIL import Image

    from kinetrack.maps import load_map

    folder = tmp_path_factory.mktemp("map")
    Image.new("L", (8, 8), 255).save(folder / "room.png")
    spec = {"image": "room.png", "resolution": 0.5, **values}
    (folder / "room.yaml").write_text(yaml.safe_dump(spec))
    try:
        grid = load_map(folder / "room.yaml")
    except ConfigError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert grid.occupied.shape == (8, 8) and grid.resolution > 0


STORE_PLANTS = st.lists(
    st.sampled_from(["lock-link", "parts-link", "junk-part", "notes", "truncated-part"]),
    max_size=3,
    unique=True,
)


@settings(max_examples=15)
@given(plants=STORE_PLANTS)
def test_a_store_with_planted_entries_runs_or_is_refused_in_one_line(plants, tmp_path_factory):
    from kinetrack.cli import main

    root = tmp_path_factory.mktemp("store")
    victim = root / "victim"
    victim.mkdir()
    (victim / "precious.txt").write_text("do not touch\n")
    (root / "tiny.toml").write_text(TINY)
    out = root / "out"
    args = ["study", "run", str(root / "tiny.toml"), "--out", str(out), "--workers", "1"]
    with pytest.raises(SystemExit):
        main([*args, "--quiet"])
    for plant in plants:
        if plant == "lock-link":
            (out / ".lock").unlink()
            (out / ".lock").symlink_to(victim / "precious.txt")
        elif plant == "parts-link":
            (out / "contacts").symlink_to(victim)
        elif plant == "junk-part":
            (out / "parts" / "part-000099.parquet").write_bytes(b"not parquet")
        elif plant == "notes":
            (out / "notes.txt").write_text("mine")
        elif plant == "truncated-part":
            part = sorted((out / "parts").glob("*.parquet"))[0]
            part.write_bytes(part.read_bytes()[:40])
    before = fingerprint(victim)
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as info:
        main([*args, "--quiet"])
    assert fingerprint(victim) == before
    if {"lock-link", "parts-link"} & set(plants):
        assert info.value.code == 2 and err.getvalue().count("\n") == 1
    else:
        assert info.value.code == 0, err.getvalue()
        if "notes" in plants:
            assert (out / "notes.txt").read_text() == "mine"


@settings(max_examples=20)
@given(
    steps=st.lists(st.integers(-3, 6), min_size=0, max_size=12),
    storage=st.sampled_from(["ros1", "sqlite3", "mcap"]),
    target_messages=st.booleans(),
)
def test_every_bag_replays_or_is_refused_in_one_line(
    steps, storage, target_messages, tmp_path_factory
):
    """Header stamps that jump, repeat or run backwards, topics with no messages: a
    replay, or one line with exit status 2."""
    import contextlib
    import io

    from kinetrack.cli import main
    from kinetrack.replay.bags import write_bag

    folder = tmp_path_factory.mktemp("bag")
    count = len(steps)
    stamps = (np.cumsum(steps) * 10**8 + 10**9).astype(np.int64)
    receive = (np.arange(count) * 10**8 + 10**9).astype(np.int64)
    line = np.column_stack([np.linspace(10, 20, count), np.full(count, 50.0)])
    positions = {"/robot1/odom": line, "/robot2/odom": line + 3.0}
    if target_messages:
        positions["/target/odom"] = line + 1.0
    name = "team.bag" if storage == "ros1" else "team"
    path = write_bag(
        folder / name, receive, positions, storage=storage, stamps_ns={"/robot1/odom": stamps}
    )
    err = io.StringIO()
    args = ["tracks", str(path), "--robots", "/robot*/odom", "--target", "/target/odom"]
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        with pytest.raises(SystemExit) as info:
            main(args)
    assert info.value.code in (0, 2), err.getvalue()
    if info.value.code == 2:
        assert err.getvalue().count("\n") == 1 and "Traceback" not in err.getvalue()
    else:
        assert target_messages and count >= 2
