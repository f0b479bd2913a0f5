"""Studies: bundled definitions, bad files, the store, resume, executors."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from kinetrack.config import ConfigError
from kinetrack.studies.catalog import BUNDLED, get_study, list_studies
from kinetrack.studies.executors import DaskExecutor
from kinetrack.studies.runner import run_study
from kinetrack.studies.spec import load_study, make_study
from kinetrack.studies.store import RESULTS_FILE, load_results


def test_bundled_studies_parse_with_right_sizes():
    studies = {s.name: s for s in list_studies()}
    assert set(studies) == set(BUNDLED)
    factorial = studies["factorial"]
    conditions = factorial.expand()
    assert len(conditions) == 256 and factorial.n_runs == 2560 and factorial.replicates == 10
    values = {
        (
            c.scenario.n_robots,
            c.scenario.arena_side,
            c.scenario.comm_radius,
            c.scenario.target_speed,
        )
        for c in conditions
    }
    assert len(values) == 256
    assert {c.scenario.robot_speed for c in conditions} == {2.0}
    lawn = studies["factorial-lawnmower"].expand()
    assert len(lawn) == 256 and {c.scenario.robot_motion for c in lawn} == {"lawnmower"}
    sweeps = studies["base-sweeps"]
    assert set(sweeps.protocols) == {"none", "pairwise", "oracle"}
    assert {g for g, _ in sweeps.condition_overrides()} == {
        "sweep:n_robots",
        "sweep:arena_side",
        "sweep:comm_radius",
        "sweep:target_speed",
    }
    coverage = [c.scenario.coverage for c in studies["coverage-sweep"].expand()]
    assert min(coverage) < 0.1 and max(coverage) >= 3.0
    speeds = [c.scenario.target_speed for c in studies["geometry"].expand()]
    assert max(speeds) >= 10 * 2.0


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (
            'name = "x"\nreplicate = 3\n',
            "unknown study key 'replicate'; did you mean 'replicates'?",
        ),
        ("replicates = 0\n", "replicates must be >= 1 (got 0)"),
        ('protocols = ["none", "pairwse"]\n', "(got 'pairwse'); did you mean 'pairwise'?"),
        ("[base]\ncomm_radiuss = 3\n", "base: unknown scenario field 'comm_radiuss'"),
        ("[grid]\nn_robots = 10\n", "grid.n_robots must be a non-empty list"),
        (
            "[sweeps]\ncomm_radius = [5, -1]\n",
            "sweep.comm_radius: comm_radius must be > 0 (got -1)",
        ),
        ("[[conditions]]\nprotocol = 'x'\n", "protocol is set by the study's protocols list"),
        ("protocols = ['x']\n", "protocols must be among"),
        ("seed = = 1\n", "cannot parse TOML"),
        ("conditions = 5\n", "conditions must be a list of tables"),
        ("conditions = [5]\n", "conditions[0] must be a table"),
        ("base = 5\n", "base must be a table"),
        ("seed = true\n", "seed must be a whole number, not a boolean"),
        ("replicates = true\n", "replicates must be a whole number, not a boolean"),
        ("[grid]\ncomm_radius = [true]\n", "not a boolean"),
        ("[sweeps]\ncomm_radius = [inf]\n", "finite number"),
        ('name = "factorial"\n[grid]\nn_robots = [5]\n', "belongs to a bundled study"),
    ],
)
def test_bad_study_files(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        get_study(path)
    message = str(info.value)
    assert needle in message and message.startswith("bad.toml: ") and "\n" not in message


def test_unknown_study_name_suggests():
    with pytest.raises(ConfigError, match="did you mean 'factorial'"):
        get_study("factoral")


def test_store_table_has_every_field(reference_table, small_study):
    study = load_study(small_study)
    assert len(reference_table) == study.n_runs == 8 * 2 * 3
    assert reference_table["run_id"].is_unique
    for column in (
        "condition",
        "replicate",
        "seed_key",
        "protocol",
        "n_robots",
        "error",
        "aoi",
        "coverage",
        "staleness",
        "kinetrack_version",
        "group",
    ):
        assert column in reference_table
    # protocols share the seed key of their condition and replicate
    keys = reference_table.groupby(["condition", "replicate"])["seed_key"].nunique()
    assert (keys == 1).all()


def test_workers_do_not_change_the_table(reference_table, small_study, tmp_path):
    two = run_study(small_study, tmp_path / "two", workers=2, progress=False)
    pd.testing.assert_frame_equal(reference_table, two)


def test_rerun_resumes_without_duplicates(reference_table, small_study, tmp_path):
    again = run_study(small_study, tmp_path / "reference", workers=1, progress=False)
    pd.testing.assert_frame_equal(reference_table, again)


def test_a_complete_store_is_read_not_written_again(reference_table, small_study, tmp_path):
    """Running a completed study again reads results.parquet, which stays the same file;
    a part newer than it, a part it lacks, or a table that lost a run is rebuilt."""
    out = tmp_path / "s"
    run_study(small_study, out, workers=1, progress=False)
    final = out / RESULTS_FILE
    before = final.stat()
    again = run_study(small_study, out, workers=1, progress=False)
    pd.testing.assert_frame_equal(reference_table, again)
    assert (final.stat().st_ino, final.stat().st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    part = sorted((out / "parts").glob("part-*.parquet"))[0]
    os.utime(part, ns=(before.st_mtime_ns + 10**9, before.st_mtime_ns + 10**9))
    pd.testing.assert_frame_equal(
        reference_table, run_study(small_study, out, workers=1, progress=False)
    )
    assert final.stat().st_ino != before.st_ino  # rewritten: a part was newer
    short = reference_table.iloc[1:]
    short.to_parquet(final, index=False)  # newer than every part, but a run short
    pd.testing.assert_frame_equal(
        reference_table, run_study(small_study, out, workers=1, progress=False)
    )
    assert len(pd.read_parquet(final)) == len(reference_table)


def test_mismatched_directory_is_refused(reference_table, tmp_path, small_study):
    other = make_study({**load_study(small_study).canonical(), "seed": 99})
    before = sorted(p.name for p in (tmp_path / "reference").rglob("*"))
    with pytest.raises(ConfigError, match="holds study 'small' with another definition"):
        run_study(other, tmp_path / "reference", workers=1, progress=False)
    assert sorted(p.name for p in (tmp_path / "reference").rglob("*")) == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not empty and is not a kinetrack study store"):
        run_study(other, foreign, workers=1, progress=False)


def test_resume_after_kill_gives_identical_table(reference_table, small_study, tmp_path):
    """Kill a study at a random point (SIGKILL), resume, and compare with no kill."""
    rng = random.Random(os.environ.get("KINETRACK_TEST_SEED", "2026"))
    for attempt in range(4):
        out = tmp_path / f"killed{attempt}"
        code = (
            f"from kinetrack.studies.runner import run_study\n"
            f"run_study({str(small_study)!r}, {str(out)!r}, workers=1, batch_size=1,"
            f" flush_seconds=0, progress=False)\n"
        )
        proc = subprocess.Popen([sys.executable, "-c", code])
        wanted = rng.randint(1, 5)  # parts to wait for; the study writes 8
        deadline = time.monotonic() + 60
        while (
            len(list((out / "parts").glob("part-*.parquet"))) < wanted
            and time.monotonic() < deadline
            and proc.poll() is None
        ):
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if (out / RESULTS_FILE).exists():
            continue  # finished before the kill; try again
        partial = load_results(out)
        if len(partial) == len(reference_table):
            continue
        assert 0 < len(partial) < len(reference_table)
        # a write the kill cut short: recorded in the journal before it began
        leftover = out / "parts" / ".kinetrack-part-999999.parquet.x7Gq2b.tmp"
        leftover.write_bytes(b"half-written")
        with open(out / ".journal", "a") as journal:
            journal.write("parts/.kinetrack-part-999999.parquet.x7Gq2b.tmp\n")
        mine = out / "results.parquet.tmp"  # a user's file: kinetrack did not write it
        mine.write_bytes(b"my notes")
        resumed = run_study(small_study, out, workers=1, progress=False)
        pd.testing.assert_frame_equal(reference_table, resumed)
        assert not leftover.exists()  # what a killed write left is cleared on resume
        assert mine.read_bytes() == b"my notes"  # and nothing else
        assert not [p for p in out.rglob(".kinetrack-*") if p.is_file()]
        return
    pytest.fail("the study always finished before it could be killed")


class KillingDaskExecutor(DaskExecutor):
    """Kills one worker process as soon as the first task has come back."""

    killed = False

    def map_unordered(self, func, tasks):
        from distributed import Client

        for result in super().map_unordered(func, tasks):
            if not self.killed:
                with Client(self.scheduler, timeout="10s") as client:
                    pids = client.run(os.getpid)
                os.kill(sorted(pids.values())[0], signal.SIGKILL)
                self.killed = True
            yield result


def test_dask_matches_local_and_survives_a_killed_worker(reference_table, small_study, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        executor = KillingDaskExecutor(scheduler=cluster.scheduler_address)
        table = run_study(small_study, tmp_path / "dask", executor, progress=False)
    assert executor.killed
    pd.testing.assert_frame_equal(reference_table, table)


def test_dask_local_cluster_started_when_no_address(
    reference_table, small_study, tmp_path, monkeypatch
):
    """The LocalCluster's scratch space (dask's locks, its scheduler's and workers'
    folders) is kept inside the store and removed: dask's default, the system's
    temporary folder, is outside what the user named."""
    import tempfile

    system_tmp = tmp_path / "system-tmp"
    system_tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(system_tmp))  # the spawned workers' temporary folder
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))  # and this process's
    table = run_study(small_study, tmp_path / "dask2", "dask", workers=2, progress=False)
    pd.testing.assert_frame_equal(reference_table, table)
    assert not any(system_tmp.iterdir()), sorted(p.name for p in system_tmp.iterdir())
    assert not list((tmp_path / "dask2").glob(".kinetrack-dask-*"))


def test_study_cli_list_show_run(tmp_path, small_study, cli):
    code, out, _ = cli("study", "list")
    assert code == 0 and all(name in out for name in BUNDLED)
    code, out, _ = cli("study", "show", "factorial")
    assert code == 0 and "256 conditions, 2560 runs; estimated" in out
    big = tmp_path / "big.toml"  # 10^6 conditions x 1000 replicates: days, said as days
    big.write_text(
        'name = "big"\nreplicates = 1000\n[grid]\n'
        + "".join(f"{k} = {[i + 1 for i in range(100)]}\n" for k in ("n_robots",))
        + "".join(f"{k} = {[float(i + 1) for i in range(100)]}\n" for k in ("comm_radius",))
        + "target_speed = ["
        + ", ".join(f"{0.01 * (i + 1):g}" for i in range(100))
        + "]\n"
    )
    code, out, _ = cli("study", "show", str(big), "--workers", "2")
    assert code == 0 and "1000000 conditions, 1000000000 runs; estimated" in out
    assert " days on 2 cores" in out, out
    from kinetrack.cli.options import readable_seconds

    assert [readable_seconds(s) for s in (0.04, 12.4, 264.0, 8640.0, 3.7e6)] == [
        "under 1 s", "12 s", "4.4 min", "2.4 h", "42.8 days"
    ]  # fmt: skip
    code, out, err = cli(
        "study", "run", str(small_study), "--out", str(tmp_path / "cli"), "--workers", "1"
    )
    assert code == 0 and "48 runs" in out
    assert "[small] 48/48 runs (100.0%)" in err  # plain progress lines off a terminal
    code, _, err = cli("study", "run", "factorial", "--out", str(tmp_path / "cli"))
    assert code == 2 and "with another definition" in err and err.count("\n") == 1
    code, _, err = cli(
        "study", "run", str(small_study), "--out", str(tmp_path / "x"), "--workers", "0"
    )
    assert code == 2 and "workers must be >= 1 (got 0)" in err


def test_load_results_on_the_top_level_api(reference_table, small_study, tmp_path):
    import kinetrack

    out = tmp_path / "store"
    run_study(small_study, out, workers=1, progress=False)
    pd.testing.assert_frame_equal(kinetrack.load_results(out), reference_table)
