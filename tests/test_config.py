"""Scenario validation: defaults, files, and one clear error per bad input."""

from __future__ import annotations

import json

import pytest

from kinetrack import ConfigError, Scenario, load_scenario, make_scenario


def test_defaults_are_the_paper_base():
    sc = Scenario()
    assert (sc.n_robots, sc.arena_side, sc.comm_radius, sc.sense_radius) == (40, 100, 10, 5)
    assert (sc.robot_speed, sc.target_speed, sc.dt, sc.duration) == (2, 2, 0.1, 200)
    assert sc.n_steps == 2000 and sc.window_steps == 1000
    assert sc.protocol == "pairwise" and sc.prior == "uninformed" and sc.estimator == "last"
    assert sc.fresh_threshold == pytest.approx(2.5)
    assert sc.coverage == pytest.approx(40 * 3.141592653589793 * 100 / 10000)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"n_robots": 0}, "n_robots must be >= 1 (got 0)"),
        ({"comm_radius": -1.0}, "comm_radius must be > 0 (got -1.0)"),
        ({"arena_side": 0}, "arena_side must be > 0 (got 0)"),
        ({"sense_radius": -2}, "sense_radius must be > 0 (got -2)"),
        ({"robot_speed": 0}, "robot_speed must be > 0 (got 0)"),
        ({"target_speed": -1}, "target_speed must be > 0 (got -1)"),
        ({"dt": 0}, "dt must be > 0 (got 0)"),
        ({"duration": 10.05}, "duration must be a whole number"),
        ({"steady_fraction": 0}, "steady_fraction must be > 0 (got 0)"),
        ({"steady_fraction": 1.2}, "steady_fraction must be <= 1 (got 1.2)"),
        ({"turn_noise": -0.1}, "turn_noise must be >= 0 (got -0.1)"),
        ({"obs_noise": -1}, "obs_noise must be >= 0 (got -1)"),
        ({"tau_fresh": 0}, "tau_fresh must be > 0 (got 0)"),
        ({"protocol": "gossip"}, "protocol must be one of 'pairwise', 'flood', 'none' or 'oracle'"),
        ({"prior": "briefd"}, "did you mean 'briefed'?"),
        ({"estimator": "kalman"}, "estimator must be one of"),
        ({"robot_motion": "levy"}, "robot_motion must be one of"),
        ({"comm_radiu": 3}, "unknown field 'comm_radiu'; did you mean 'comm_radius'?"),
        ({"n_robots": "many"}, "n_robots must be a whole number (got 'many')"),
        ({"n_robots": 2.5}, "n_robots must be a whole number (got 2.5)"),
        ({"arena_side": float("nan")}, "arena_side must be a finite number"),
        ({"robot_speed": 2000.0}, "robot_speed must be < arena_side / dt"),
    ],
)
def test_bad_input_gives_one_clear_error(values, message):
    with pytest.raises(ConfigError) as info:
        make_scenario(values)
    text = str(info.value)
    assert message in text
    assert "\n" not in text


@pytest.mark.parametrize("fmt", ["toml", "yaml", "json"])
def test_load_from_files(tmp_path, fmt):
    values = {"n_robots": 12, "comm_radius": 7.5, "protocol": "flood"}
    path = tmp_path / f"s.{fmt}"
    if fmt == "toml":
        path.write_text('n_robots = 12\ncomm_radius = 7.5\nprotocol = "flood"\n')
    elif fmt == "yaml":
        path.write_text("n_robots: 12\ncomm_radius: 7.5\nprotocol: flood\n")
    else:
        path.write_text(json.dumps(values))
    sc = load_scenario(path, n_robots=13)
    assert (sc.n_robots, sc.comm_radius, sc.protocol) == (13, 7.5, "flood")


def test_file_errors_name_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("comm_radius = -3\n")
    with pytest.raises(ConfigError, match=r"bad.toml: comm_radius must be > 0 \(got -3\)"):
        load_scenario(path)
    path.write_text("comm_radius = = 3\n")
    with pytest.raises(ConfigError, match="bad.toml: cannot parse TOML"):
        load_scenario(path)
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")


def test_option_codes_are_the_choices_and_count_from_zero():
    """The kernels index by code and the config offers the names: one enum gives both."""
    import typing

    from kinetrack import codes
    from kinetrack.config import Scenario

    for family, field in [
        (codes.ProtocolCode, "protocol"),
        (codes.RobotMotionCode, "robot_motion"),
        (codes.TargetMotionCode, "target_motion"),
        (codes.PriorCode, "prior"),
        (codes.EstimatorCode, "estimator"),
    ]:
        assert [int(member) for member in family] == list(range(len(family)))
        choices = typing.get_args(Scenario.model_fields[field].annotation)
        assert choices == codes.names(family)
        for name in choices:
            assert codes.code(family, name) == choices.index(name)
