"""Hostile input through every route: one clear error (or a valid run), never a traceback.

Property-based: hypothesis draws hostile values for every Scenario field and every study
key; each must give a valid object or one single-line :class:`ConfigError`.
"""

from __future__ import annotations

import math
import re
import tracemalloc
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinetrack.config import FIELD_NAMES, ConfigError, Scenario, check_seed, make_scenario
from kinetrack.engine.simulate import simulate, simulate_run
from kinetrack.studies.spec import STUDY_FIELDS, make_study

HOSTILE = st.one_of(
    st.sampled_from(
        [
            math.inf,
            -math.inf,
            math.nan,
            True,
            False,
            None,
            0,
            -1,
            -0.0,
            1e-320,
            1e-300,
            1e300,
            1.7e308,
            10**30,
            2**63,
            -(2**63),
            "",
            "inf",
            "nan",
            "-1",
            "1e400",
            "ten",
            [],
            [1],
            {},
            {"a": 1},
            "crw",
            "pairwise",
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=8),
)


WORK_CAP = 200_000
"""Robot-steps x targets a drawn run may cost (a few milliseconds). Larger valid draws
are checked for validity only: their runs are not what these tests are about, and a
draw such as dt = 1e-9 or K = 10**6 would make one example run for minutes."""


def run_work(scenario: Scenario) -> int:
    """Robot-steps times targets of one run (map cells count as robots: a fine map is
    built and searched cell by cell)."""
    if scenario.map_resolution is None:
        cells = 0
    else:
        cells = int(min(scenario.arena_side / scenario.map_resolution, 1e9) ** 2)
    return scenario.n_robots * scenario.n_steps * scenario.n_targets + cells


def assert_one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELD_NAMES), value=HOSTILE)
def test_every_field_gives_a_scenario_or_one_clear_error(field, value):
    try:
        scenario = make_scenario({field: value})
    except ConfigError as exc:
        assert_one_line(exc)
        assert field in str(exc) or "coverage" in str(exc) or "steps" in str(exc)
        return
    for name in FIELD_NAMES:  # every accepted number is finite and not a boolean
        got = getattr(scenario, name)
        if Scenario.model_fields[name].annotation is bool:  # a switch (line_of_sight)
            assert isinstance(got, bool)
            continue
        assert not isinstance(got, bool)
        assert not isinstance(got, float) or math.isfinite(got)
    assert scenario.coverage > 0 and math.isfinite(scenario.coverage)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELD_NAMES), value=HOSTILE)
def test_an_accepted_hostile_value_runs_or_is_refused_cleanly(field, value):
    """Short runs with one hostile field: valid finite metrics or one clear error."""
    base = {"duration": 2.0, "n_robots": 8}
    try:
        scenario = make_scenario({**base, field: value})
    except ConfigError:
        return
    if run_work(scenario) > WORK_CAP:
        return  # valid but long: not what this test is about
    try:
        metrics = simulate_run(scenario, seed=3).metrics
    except ConfigError as exc:
        assert_one_line(exc)
        return
    for name in ("error", "aoi", "informed_fraction", "coverage", "staleness"):
        assert math.isfinite(metrics[name]), (field, value, name)


STUDY_VALUES = st.one_of(
    HOSTILE,
    st.lists(HOSTILE, max_size=3),
    st.dictionaries(st.sampled_from(["n_robots", "dt", "bogus"]), HOSTILE, max_size=2),
    st.dictionaries(
        st.sampled_from(["n_robots", "comm_radius"]), st.lists(HOSTILE, max_size=3), max_size=2
    ),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(STUDY_FIELDS), value=STUDY_VALUES)
def test_every_study_key_gives_a_study_or_one_clear_error(key, value):
    data = {"name": "hostile", "base": {"duration": 1.0}}
    data[key] = value
    try:
        study = make_study(data)
    except ConfigError as exc:
        assert_one_line(exc)
        return
    assert 0 <= study.seed < 2**63 and study.replicates >= 1
    assert study.n_runs == study.n_conditions * len(study.protocols) * study.replicates


@pytest.mark.parametrize("seed", [-1, 2**63, 2**64, True, 1.5, "7"])
def test_seeds_outside_the_range_are_refused(seed):
    with pytest.raises(ConfigError, match="seed must be"):
        check_seed(seed)
    with pytest.raises(ConfigError, match="seed"):
        simulate({"duration": 1.0}, replicates=1, seed=seed)
    if not isinstance(seed, str):  # a study file's "7" reads as 7, as pydantic does
        with pytest.raises(ConfigError, match="seed"):
            make_study({"name": "s", "seed": seed})


def test_largest_seed_works_and_is_stored(tmp_path):
    from kinetrack.studies.runner import run_study

    study = make_study(
        {"name": "big-seed", "seed": 2**63 - 1, "replicates": 1, "base": {"duration": 1.0}}
    )
    table = run_study(study, tmp_path / "store", workers=1, progress=False)
    assert int(table["seed"].iloc[0]) == 2**63 - 1


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"comm_radius": True}, "comm_radius must be a number, not a boolean"),
        ({"n_robots": False}, "n_robots must be a number, not a boolean"),
        ({"comm_radius": math.inf}, "comm_radius must be a finite number"),
        ({"duration": "inf"}, "duration must be a finite number"),
        ({"tau_fresh": math.nan}, "tau_fresh must be a finite number"),
        ({"arena_side": 1e12}, "arena_side must be <= 1e+09"),
        ({"comm_radius": 1e-300}, "coverage"),
        ({"dt": 1e-320}, "dt must be large enough"),
        ({"n_robots": 10**30}, "n_robots must be <= "),
    ],
)
def test_non_finite_boolean_and_absurd_values(values, needle):
    with pytest.raises(ConfigError, match=re.escape(needle)):
        make_scenario(values)


def test_memory_is_checked_before_allocation(monkeypatch):
    tracemalloc.start()
    with pytest.raises(ConfigError, match=r"needs about .* of memory, more than the .* available"):
        simulate({"n_robots": 10**12}, replicates=1)
    with pytest.raises(ConfigError, match="needs about"):
        simulate({"duration": 1e9}, replicates=1)
    with pytest.raises(ConfigError, match="needs about"):
        simulate({"duration": 1.0}, replicates=10**10)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50e6  # refused before anything large was allocated
    monkeypatch.setenv("KINETRACK_MEMORY_LIMIT", "1M")
    with pytest.raises(ConfigError, match="1 MiB available"):
        simulate({"duration": 10.0}, replicates=1)


def test_a_huge_grid_is_expanded_lazily():
    """10 million conditions: defining, counting, costing and listing a few stay small."""
    from kinetrack.studies.runner import estimate_seconds

    levels = [float(v) for v in range(1, 11)]
    grid = {
        "n_robots": list(range(1, 11)),
        "comm_radius": levels,
        "arena_side": [50.0 + 10 * v for v in levels],
        "target_speed": levels,
        "robot_speed": levels,
        "sense_radius": levels,
        "turn_noise": [v / 10 for v in levels],
    }
    tracemalloc.start()
    study = make_study({"name": "huge", "replicates": 1, "grid": grid})
    assert study.n_conditions == 10**7 and study.n_runs == 10**7
    assert estimate_seconds(study) > 0
    first = next(study.iter_conditions())
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert first.index == 0 and peak < 100e6


def test_a_huge_grid_with_a_bad_corner_is_refused_before_running():
    grid = {"n_robots": list(range(1, 201)), "dt": [0.1, 0.3], "duration": [10.0, 20.0]}
    grid["arena_side"] = [float(v) for v in range(100, 200)]
    with pytest.raises(ConfigError, match="whole number"):
        make_study({"name": "bad", "grid": grid})  # 20.0 / 0.3 is not whole
    grid["dt"] = [0.1, 0.2]
    grid["robot_speed"] = [1.0, 2000.0]  # 2000 * 0.2 >= 100 at the smallest arena
    with pytest.raises(ConfigError, match="robot_speed must be <"):
        make_study({"name": "bad", "grid": grid})


def test_the_largest_seed_in_a_study_file(tmp_path):
    from kinetrack.studies.catalog import get_study

    path = tmp_path / "study.toml"
    path.write_text('name = "x"\nseed = 9223372036854775807\n[base]\nduration = 1.0\n')
    assert get_study(path).seed == 2**63 - 1


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"\x00\xff\xfe\x00binary", "is not UTF-8 text"),
        (b"\xe9t\xe9 = 1\n", "is not UTF-8 text"),
        (b"n_robots = = 3", "cannot parse TOML"),
    ],
)
def test_binary_and_broken_files(tmp_path, content, needle, cli):
    for name in ("scenario.toml", "study.toml"):
        (tmp_path / name).write_bytes(content)
    code, _, err = cli("run", "--config", tmp_path / "scenario.toml")
    assert code == 2 and needle in err and err.count("\n") == 1
    code, _, err = cli("study", "show", tmp_path / "study.toml")
    assert code == 2 and needle in err and err.count("\n") == 1


def test_a_folder_as_a_file(tmp_path, cli):
    code, _, err = cli("run", "--config", tmp_path)
    assert code == 2 and err.count("\n") == 1
    code, _, err = cli("study", "show", str(tmp_path) + ".toml")
    assert code == 2 and "does not exist" in err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--seed", "-1"], "--seed must be >= 0 and < 2**63 (got -1)"),
        (["run", "--seed", str(2**63)], "--seed must be >= 0 and < 2**63"),
        (["run", "--comm-radius", "inf"], "comm_radius must be a finite number"),
        (["run", "--comm-radius", "true"], "comm_radius"),
        (["run", "--replicates", "0"], "--replicates must be >= 1 (got 0)"),
        (["run", "--workers", "-3"], "--workers must be >= 1 (got -3)"),
        (["run", "--n-robots", "100000000000"], "needs about"),
        (["diagnose", "--aoi", "inf"], "--aoi must be a finite number"),
        (["design", "--target-error", "nan", "--vary", "n_robots"], "finite number"),
        (["design", "--target-error", "2", "--vary", "n_robots"], "error: --target-error must"),
        (["run", "--series"], "requires an argument. (see 'kinetrack run --help')"),
        (["study", "run", "x", "--replicates"], "(see 'kinetrack study run --help')"),
        (["animate", "--out", "x.gif", "--fps", "0"], "--fps must be >= 1"),
        (["study", "show", "factorial", "--replicates", "0"], "--replicates must be >= 1"),
        (["analyze", "/nonexistent/store", "--out", "r"], "does not exist"),
        (["reproduce", "--out", "r", "--band-quantiles", "0.9", "0.1"], "0 < low < high < 1"),
        (["reproduce", "--out", "r", "--connected-threshold", "-1"], "must be > 0"),
        (["reproduce", "--out", "r", "--connected-threshold", "50"], "--connected-threshold must"),
        (["tracks", "x.csv", "--target-id", "t", "--dt", "inf"], "--dt must be a finite"),
        (["study", "run", "geometry", "--out", "r", "--workers", "100000"], "worker processes"),
        (["reproduce", "--out", "r", "--workers", "100000", "--quick"], "use fewer workers"),
    ],
)
def test_cli_refusals_are_one_line_exit_2(cli, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(*args)
    assert code == 2, (out, err)
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "r").exists()  # refused before anything was written


def leaf_commands() -> dict[str, Any]:
    """Every command of the command line that runs (not a group), by its words."""
    import click

    from kinetrack.cli import cli as group

    def leaves(command, words):
        if isinstance(command, click.Group):
            context = click.Context(command)
            for name in command.list_commands(context):
                yield from leaves(command.get_command(context, name), [*words, name])
        else:
            yield " ".join(words), command

    return dict(leaves(group, []))


def required_flags() -> list[tuple[list[str], list[str]]]:
    """Each command with required options: its words (with a dummy value for each
    argument) and the flags it cannot run without."""
    import click

    found = []
    for words, command in leaf_commands().items():
        flags = [p.opts[-1] for p in command.params if p.required and isinstance(p, click.Option)]
        arguments = [a for a in command.params if isinstance(a, click.Argument)]
        if flags:
            found.append(([*words.split(), *("x" for _ in arguments)], flags))
    return found


REQUIRED = required_flags()


def test_no_two_options_of_a_command_share_a_flag_or_a_destination():
    """animate's --map-file (a simulation's map) and --map (a log's) once both wrote
    ``map_file``: click keeps one value, and the other flag was read as it."""
    import collections

    commands = leaf_commands()
    assert {"animate", "run", "tracks", "study run", "design"} <= set(commands)
    for words, command in commands.items():
        for kind in ([p.name for p in command.params], [o for p in command.params for o in p.opts]):
            shared = [name for name, count in collections.Counter(kind).items() if count > 1]
            assert not shared, f"kinetrack {words}: {shared} used twice"


@pytest.mark.parametrize(("words", "flags"), REQUIRED, ids=[" ".join(w) for w, _ in REQUIRED])
def test_a_missing_required_flag_is_named_as_the_flag(cli, tmp_path, monkeypatch, words, flags):
    """click 8.3+ takes an explicit ``default=None`` as a default: ``--out`` of animate and
    surrogate went unchecked, and they failed with a TypeError traceback."""
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(*words)
    assert code == 2, (out, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert any(err.startswith(f"error: missing {flag} (see 'kinetrack ") for flag in flags), err
    assert not any(tmp_path.iterdir())


def test_unwritable_outputs_are_refused_before_the_work(cli, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = cli("run", "--duration", "1", "--series", blocker / "s.csv")
    assert code == 2 and "--series" in err and err.count("\n") == 1
    code, _, err = cli("run", "--duration", "1", "--series", tmp_path)
    assert code == 2 and "--series" in err
    code, _, err = cli("diagnose", "--plot", blocker / "map.png")
    assert code == 2 and "--plot" in err
    code, _, err = cli("study", "run", "geometry", "--out", blocker)
    assert code == 2 and "--out" in err and "is a file" in err
    code, _, err = cli("reproduce", "--out", blocker)
    assert code == 2 and "--out" in err


def test_read_only_store_is_refused(tmp_path, small_study, cli, monkeypatch):
    """A read-only store (here: every write probe fails as on a read-only mount, since
    root may write anywhere) is refused before any run, with nothing changed."""
    import errno
    import tempfile

    store = tmp_path / "store"
    code, _, _ = cli("study", "run", small_study, "--out", store, "--workers", "1", "--quiet")
    assert code == 0
    before = sorted(p.name for p in (store / "parts").iterdir())
    real = tempfile.mkstemp

    def read_only(*args, **kwargs):
        if str(kwargs.get("prefix", "")).startswith(".kinetrack-write-test"):
            raise OSError(errno.EROFS, "Read-only file system")
        return real(*args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    code, _, err = cli("study", "run", small_study, "--out", store)
    assert code == 2 and "--out" in err and "cannot be written (Read-only file system)" in err
    code, _, err = cli("reproduce", "--out", tmp_path / "report")
    assert code == 2 and "cannot be written" in err
    assert sorted(p.name for p in (store / "parts").iterdir()) == before


def test_long_values_are_cut_so_the_message_stays_readable():
    with pytest.raises(ConfigError) as info:
        make_scenario({"n_robots": "9" * 5000})
    assert len(str(info.value)) < 200 and "(5000 characters)" in str(info.value)
    with pytest.raises(ConfigError) as info:
        make_scenario({"protocol": "x" * 500})
    assert len(str(info.value)) < 250 and "must be one of" in str(info.value)


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"protocols": "pairwise"}, "protocols must be a list (got 'pairwise')"),
        ({"name": 5}, "name must be non-empty text (got 5)"),
        ({"name": ""}, "name must be non-empty text"),
        ({"grid": {"n_robots": 5}}, "grid.n_robots must be a non-empty list"),
        ({"grid": {"n_robots": [5, 6, 5]}}, "grid.n_robots must not repeat a value (got [5, 6,"),
        ({"sweeps": {"target_speed": [1, 1.0]}}, "sweeps.target_speed must not repeat a value"),
        (
            {"conditions": [{"n_robots": 10}, {"n_robots": 20}, {"n_robots": 10.0}]},
            "conditions[2] must not repeat conditions[0] (got {'n_robots': 10.0})",
        ),
    ],
)
def test_study_values_of_the_wrong_kind(data, needle):
    with pytest.raises(ConfigError) as info:
        make_study(data)
    assert needle in str(info.value)


@pytest.mark.parametrize(
    "data",
    [
        {"base": {"protocol": "flood"}},
        {"grid": {"protocol": ["flood", "none"]}},
        {"conditions": [{"protocol": "oracle"}]},
    ],
)
def test_protocol_inside_conditions_is_refused_not_ignored(data):
    """The study's protocols list sets each run's protocol; one given elsewhere would be
    silently overridden, so it is refused."""
    with pytest.raises(ConfigError, match="protocol is set by the study's protocols list"):
        make_study({"name": "p", **data})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=st.dictionaries(st.sampled_from(FIELD_NAMES), HOSTILE, min_size=2, max_size=4))
def test_several_hostile_fields_at_once(values):
    try:
        scenario = make_scenario(values)
    except ConfigError as exc:
        assert_one_line(exc)
        return
    assert math.isfinite(scenario.coverage) and scenario.n_steps >= 1


FLAG_TEXT = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "true", "1e400", "-1", "0", "1e-320", "", "x"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(10**20), 10**20).map(str),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELD_NAMES), text=FLAG_TEXT)
def test_every_flag_gives_a_run_or_one_line_exit_2(field, text):
    from kinetrack.cli import main

    flag = "--" + field.replace("_", "-")
    base = {"--duration": "2", "--n-robots": "6"}
    base.pop(flag, None)
    try:  # the same text the flag hands to the model: a valid but huge run is not run
        given = {k[2:].replace("-", "_"): v for k, v in base.items()}
        if run_work(make_scenario({**given, field: text})) > WORK_CAP:
            return
    except ConfigError:
        pass  # refused: the command line must refuse it too, in one line
    args = ["run", "--replicates", "1", *[a for pair in base.items() for a in pair], flag, text]
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        with pytest.raises(SystemExit) as info:
            main(args)
    code = info.value.code
    assert code in (0, 2), (args, err.getvalue())
    if code == 2:
        assert err.getvalue().count("\n") == 1 and "Traceback" not in err.getvalue()
