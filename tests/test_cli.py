"""The command line: exit statuses, one-line errors, JSON and series output."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest


def test_run_json_has_every_parameter_and_metric(cli):
    code, out, _ = cli(
        "run",
        "--json",
        "--replicates",
        "3",
        "--duration",
        "20",
        "--n-robots",
        "25",
        "--seed",
        "5",
    )
    assert code == 0
    payload = json.loads(out)
    assert payload["n_robots"] == 25 and payload["comm_radius"] == 10.0
    assert payload["replicates"] == 3 and payload["seed"] == 5
    for name in (
        "error",
        "aoi",
        "informed_fraction",
        "fresh_fraction",
        "neighbors",
        "encounter_rate",
        "pair_encounter_rate",
        "coverage",
        "staleness",
        "error_informed",
        "aoi_informed",
    ):
        assert set(payload[name]) == {"mean", "se", "unit"}
    assert payload["coverage"]["mean"] == pytest.approx(25 * math.pi * 100 / 1e4)


def test_run_table_and_series(cli, tmp_path):
    path = tmp_path / "series.csv"
    code, out, _ = cli("run", "--replicates", "2", "--duration", "10", "--series", str(path))
    assert code == 0
    assert "error" in out and "Lambda" in out
    series = pd.read_csv(path)
    assert list(series.columns) == ["replicate", "step", "t", "aoi", "error", "informed_fraction"]
    assert len(series) == 2 * 100


def test_config_file_and_flag_override(cli, tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("n_robots: 12\nprotocol: flood\nduration: 10\n")
    code, out, _ = cli(
        "run", "--config", str(cfg), "--n-robots", "14", "--json", "--replicates", "1"
    )
    payload = json.loads(out)
    assert code == 0 and payload["n_robots"] == 14 and payload["protocol"] == "flood"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--comm-radius", "-1"], "comm_radius must be > 0 (got -1)"),
        (["--n-robots", "0"], "n_robots must be >= 1 (got 0)"),
        (["--duration", "10.05"], "duration must be a whole number"),
        (["--steady-fraction", "1.5"], "steady_fraction must be <= 1 (got 1.5)"),
        (["--protocol", "pairwse"], "did you mean 'pairwise'?"),
        (["--comm-radiu", "3"], "--comm-radius"),
        (["--replicates", "0"], "replicates must be >= 1 (got 0)"),
    ],
)
def test_bad_input_exits_2_with_one_line(cli, args, needle):
    code, out, err = cli("run", *args)
    assert code == 2
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_config_file(cli, tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("comm_radiuss = 4\n")
    code, _, err = cli("run", "--config", str(cfg))
    assert (
        code == 2 and "bad.toml: unknown field 'comm_radiuss'; did you mean 'comm_radius'?" in err
    )


def test_bad_series_path_writes_nothing(cli, tmp_path):
    target = tmp_path / "keep.csv"
    target.write_text("precious\n")
    code, _, err = cli("run", "--series", str(target), "--n-robots", "-3")
    assert code == 2 and target.read_text() == "precious\n"


def test_no_arguments_prints_the_help(cli):
    code, out, err = cli()
    assert code == 0 and "Usage: kinetrack" in out and not err
    commands = out.split("Commands:")[1]
    assert "..." not in commands.replace("DIR...", "")  # whole first lines, not cut
    assert "Simulate one scenario; print metric means with standard errors" in out


def test_flags_show_their_types_and_choices(cli):
    code, out, _ = cli("run", "--help")
    assert code == 0
    assert "--n-robots INTEGER" in out and "--comm-radius FLOAT" in out
    assert "[pairwise|flood|none|oracle]" in out and "[crw|lawnmower|rendezvous]" in out
    assert "(default None)" not in out and "--seed SEED" in out
    code, out, _ = cli("study", "--help")
    assert "..." not in out.split("Commands:")[1]


def test_json_carries_units(cli):
    code, out, _ = cli("run", "--json", "--replicates", "1", "--duration", "5")
    payload = json.loads(out)
    assert payload["aoi"]["unit"] == "s" and payload["error"]["unit"] == "d_max"
    assert payload["encounter_rate"]["unit"] == "1/s" and payload["units"]["comm_radius"] == "m"


def test_first_progress_line_does_not_guess_an_eta(monkeypatch):
    """The first result arrives after start-up (spawning, loading the engine): no ETA from
    it; later lines use the rate since then."""
    import io

    from kinetrack.studies import runner

    clock = iter([10.0, 10.0, 10.0, 11.0, 11.0])
    monkeypatch.setattr(runner.time, "monotonic", lambda: next(clock))
    stream = io.StringIO()
    reporter = runner.ProgressReporter(100, 0, "s", stream=stream, every_seconds=0.0)
    reporter.advance(10)  # t = 10 s: start-up included, no rate yet
    reporter.advance(10)  # t = 11 s: 10 runs in 1 s since the first result
    first, second = stream.getvalue().splitlines()
    assert "ETA after the next results" in first
    assert "10.0 runs/s" in second and "ETA 8 s" in second


def test_a_write_that_fails_late_is_one_line(cli, tmp_path, monkeypatch):
    """A disk that fills after the checks (here: the series write fails) gives one line."""
    import errno

    from kinetrack import outputs

    def full(frame, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(outputs, "write_csv", full)
    code, _, err = cli(
        "run", "--duration", "1", "--replicates", "1", "--series", tmp_path / "s.csv"
    )
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err


def test_many_targets_keep_the_table_readable(cli):
    """Per-target rows stop after four targets in the human table (a note says so);
    --json keeps every one."""
    args = ("run", "--replicates", "1", "--duration", "2", "--n-robots", "6", "--n-targets", "50")
    code, out, err = cli(*args)
    assert code == 0, err
    assert "error_target_3" in out and "error_target_4" not in out
    assert "per-target metrics shown for targets 0-3 of 50; --json gives all 100" in out
    code, out, _ = cli(*args, "--json")
    payload = json.loads(out)
    metrics = payload.get("metrics", payload)
    assert {f"aoi_target_{k}" for k in range(50)} <= set(metrics)


def test_library_messages_name_arguments_and_the_cli_names_flags(tmp_path):
    """A library error names the argument in backquotes; each command maps it to its flag
    (its own table, else the argument as click spells it)."""
    from kinetrack import ConfigError
    from kinetrack.animation.replay import animate_log
    from kinetrack.cli.options import as_flags

    with pytest.raises(ConfigError) as info:
        animate_log(tmp_path / "a.gif", target_id="3")
    assert str(info.value) == "`target_id` applies only with `tracks_path` LOG"
    assert as_flags(str(info.value), {"tracks_path": "--tracks"}) == (
        "--target-id applies only with --tracks LOG"
    )
    assert as_flags("raise `max_runs`; `over`", {"over": "--over"}) == "raise --max-runs; --over"


def test_a_run_the_cost_model_expects_to_be_long_says_so_first(capsys):
    from kinetrack import make_scenario
    from kinetrack.cli.run import LONG_RUN_SECONDS, say_if_long
    from kinetrack.engine.plan import pairs_in_range, run_seconds

    crowd = make_scenario(n_robots=2_000_000, duration=1.0)
    assert pairs_in_range(crowd) == pytest.approx(2e6 * (2e6 - 1) / 2 * math.pi * 0.01)
    assert run_seconds(crowd, 1) > LONG_RUN_SECONDS > run_seconds(make_scenario(), 10, 2)
    doubled = crowd.replace(n_robots=4_000_000)  # the pairs' work grows as N^2
    assert run_seconds(doubled, 1) / run_seconds(crowd, 1) == pytest.approx(4, rel=0.01)
    assert run_seconds(crowd, 4, 2) == pytest.approx(2 * run_seconds(crowd, 1))
    say_if_long(crowd, 1, 2)
    err = capsys.readouterr().err
    assert err.startswith("note: this may take about") and "2e+06 robots" not in err
    assert "2000000 robots, about 6.28e+10 pairs within radio range" in err
    say_if_long(make_scenario(), 10, 2)
    assert capsys.readouterr().err == ""
