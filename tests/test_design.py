"""Design tools: theory, surrogate, diagnose, inverse design, tracks, animation."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from kinetrack import make_scenario, simulate, theory
from kinetrack.config import ConfigError
from kinetrack.design import surrogate as surrogate_module
from kinetrack.design.diagnose import (
    apply_intervention,
    binding_limit,
    diagnose,
)
from kinetrack.design.inverse import design
from kinetrack.design.surrogate import Surrogate, fit_gamma
from kinetrack.engine.simulate import Run, simulate_run
from kinetrack.replay.tracks import analyze_tracks, write_tracks


# ------------------------------------------------------------------------------ theory
def test_geometry_reference_against_monte_carlo(seed):
    rng = np.random.default_rng(seed)
    a, b = rng.random((2, 2_000_000, 2))
    assert np.linalg.norm(a - b, axis=1).mean() / math.sqrt(2) == pytest.approx(
        theory.GEOMETRY_ERROR, abs=1e-3
    )


def test_finite_box_factor_against_monte_carlo(seed):
    """c is the density of pair separations at r_c relative to the unbounded plane."""
    rng = np.random.default_rng(seed)
    a, b = rng.random((2, 4_000_000, 2))
    d = np.linalg.norm(a - b, axis=1)
    r, width = 0.2, 0.01
    share = ((d > r - width / 2) & (d < r + width / 2)).mean()
    se = math.sqrt(share * (1 - share) / d.size)  # binomial standard error of the share
    expected = theory.finite_box_factor(r, 1.0) * 2 * math.pi * r * width
    assert abs(share - expected) <= 4 * se


def test_per_robot_rate_against_simulation(seed):
    sc = make_scenario(n_robots=150, arena_side=800.0, comm_radius=8.0, steady_fraction=1.0)
    df = simulate(sc, replicates=8, seed=seed)
    predicted = theory.per_robot_encounter_rate(150, 2.0, 8.0, 800.0)
    se = df["encounter_rate"].std(ddof=1) / math.sqrt(len(df))
    assert abs(df["encounter_rate"].mean() - predicted) <= 4 * se
    assert theory.ideal_aoi(2.0, 10.0, 1.0) == pytest.approx(math.pi**2 * 10 / 16)


def test_gamma_fit_recovers_known_coefficients():
    coverage = np.logspace(-1.5, 1.5, 40)
    u = np.log10(coverage)
    gamma = np.exp(0.3 - 0.2 * u + 0.5 * u**2)
    means = pd.DataFrame({"coverage": coverage, "robot_speed": 2.0, "comm_radius": 10.0})
    means["aoi"] = gamma * theory.ideal_aoi(2.0, 10.0, coverage)
    fit = fit_gamma(means)
    assert fit["coef"] == pytest.approx([0.5, -0.2, 0.3], abs=1e-9)
    assert fit["r2_log_gamma"] == pytest.approx(1.0)


def test_shipped_gamma_model_predicts_aoi(seed):
    """The Gamma model's AoI is within its stated fit quality of simulation."""
    surrogate = Surrogate.load()
    for motion in ("crw", "lawnmower"):
        quality = surrogate_module.gamma_fit_quality(motion)
        assert quality["conditions"] == 256 and 0 < quality["r2_log_gamma"] <= 1
        sc = make_scenario(robot_motion=motion)
        measured = simulate(sc, replicates=10, seed=seed)["aoi"].mean()
        predicted = surrogate_module.predicted_aoi(2.0, 10.0, sc.coverage, motion)
        assert predicted == pytest.approx(surrogate.predict(sc).aoi)
        assert abs(predicted / measured - 1) < 2 * quality["rms_relative_aoi_error"]


# ----------------------------------------------------------------------------- diagnose
@pytest.mark.parametrize(
    ("design_values", "limit"),
    [
        ({"n_robots": 10, "arena_side": 200.0, "comm_radius": 5.0}, "access"),
        ({"n_robots": 80, "comm_radius": 20.0, "target_speed": 0.5}, "staleness"),
        ({"target_speed": 32.0}, "geometry"),
    ],
)
def test_diagnose_names_the_regime(design_values, limit):
    result = diagnose(make_scenario(design_values))
    assert result.limit == limit
    gains = [i.predicted_gain for i in result.interventions]
    assert gains == sorted(gains, reverse=True)


def test_diagnose_with_simulation_measures_and_confirms(seed):
    sc = make_scenario(target_speed=32.0)
    result = diagnose(sc, simulate=True, replicates=3, seed=seed)
    assert result.aoi_source == "simulated" and result.limit == "geometry"
    assert result.staleness >= theory.GEOMETRY_STALENESS
    assert all(i.simulated_error is not None for i in result.interventions)
    simulated = [i.simulated_gain for i in result.interventions]
    assert simulated == sorted(simulated, reverse=True)
    for item in result.interventions:  # paired on common seeds: the interval is the gain's
        low, high = item.simulated_gain_interval
        assert low <= item.simulated_gain <= high
        assert item.within_noise == (low <= 0.0 <= high)
        changed = simulate(apply_intervention(sc, item.name), replicates=3, seed=seed)
        base = simulate(sc, replicates=3, seed=seed)
        differences = base["error"] - changed["error"]
        assert item.simulated_gain == pytest.approx(differences.mean(), rel=1e-12, abs=1e-15)
        assert item.simulated_gain_se == pytest.approx(differences.std(ddof=1) / math.sqrt(3))


def test_paired_gain_is_within_noise_when_its_interval_holds_zero():
    from kinetrack.design.diagnose import paired_gain

    gain, se, (low, high), noise = paired_gain([0.5, 0.4, 0.6], [0.3, 0.2, 0.4])
    assert gain == pytest.approx(0.2) and se == pytest.approx(0.0) and not noise
    gain, _, (low, high), noise = paired_gain([0.5, 0.4, 0.6], [0.6, 0.3, 0.55])
    assert noise and low < 0 < high


def test_binding_limit_boundaries():
    assert binding_limit(0.1, 0.1, 0.75) == "access"
    assert binding_limit(2.0, 0.1, 0.75) == "staleness"
    assert binding_limit(2.0, theory.GEOMETRY_STALENESS, 0.75) == "geometry"


def test_diagnose_cli_json_and_plot(cli, tmp_path):
    plot = tmp_path / "map.png"
    code, out, _ = cli("diagnose", "--json", "--n-robots", "20", "--aoi", "30", "--plot", str(plot))
    assert code == 0
    payload = json.loads(out)
    assert payload["aoi_source"] == "measured" and payload["aoi"] == 30
    assert payload["limit"] in ("access", "staleness", "geometry")
    assert {"coverage", "staleness", "error", "error_low", "error_high", "interventions"} <= set(
        payload
    )
    assert payload["staleness"] == pytest.approx(2.0 * 30 / (100 * math.sqrt(2)))
    with Image.open(plot) as image:
        assert image.format == "PNG"
    code, _, err = cli("diagnose", "--aoi", "-3")
    assert code == 2 and "error: --aoi must be > 0 (got -3" in err


def test_diagnose_says_when_the_design_is_outside_the_surrogates_data(cli):
    from kinetrack.design.surrogate import Surrogate

    surrogate = Surrogate.load()
    points = surrogate.data["factorial_points"]
    low, high = min(points["coverage"]), max(points["coverage"])
    x_low, x_high = min(points["staleness"]), max(points["staleness"])
    assert surrogate.outside_data(low, x_high) == surrogate.outside_data(high, x_low) == ""
    below = surrogate.outside_data(low / 2, x_low)
    assert f"Lambda = {low / 2:.3g} is outside its {low:.3g} to {high:.3g}" in below
    assert "X =" not in below and "extrapolations" in below
    assert f"X = {2 * x_high:.3g} is outside" in surrogate.outside_data(1.0, 2 * x_high)
    # a short run: its start weighs more than in the factorial's 200 s runs (the surrogate
    # predicted 0.256 for 20 s runs that simulate to about 0.9)
    assert surrogate.outside_data(low, x_high, 200.0) == surrogate.outside_data(low, x_high, 900.0)
    short = surrogate.outside_data(low, x_high, 20.0)
    assert "a run of 20 s is shorter than its runs' 200 s" in short and "Lambda =" not in short
    code, out, _ = cli("diagnose", "--duration", "20")
    assert code == 0 and "a run of 20 s is shorter than its runs' 200 s" in out
    code, out, _ = cli("diagnose", "--n-robots", "2", "--arena-side", "100000")
    assert code == 0 and "note: this design lies outside the surrogate's data" in out
    assert "--simulate measures them" in out
    code, out, _ = cli("diagnose", "--json", "--n-robots", "2", "--arena-side", "100000")
    assert "Lambda = 6.28e-08" in json.loads(out)["outside_data"]
    code, out, _ = cli("diagnose")
    assert code == 0 and "outside the surrogate's data" not in out


UNSEEN_CHANGES = {
    "protocol": "none",
    "n_targets": 3,
    "bandwidth": 1,
    "prior": "briefed",
    "target_motion": "billiard",
    "obs_noise": 2.0,
    "uninformed_error": 0.5,
    "sense_radius": 8.0,
    "turn_noise": 1.5,
}


def test_the_unseen_fields_are_those_the_surrogate_never_reads():
    """Each field a diagnosis calls unseen leaves every prediction as it was, bit for bit
    (a lossy, failing team of groups included), and the list is the whole of it."""
    from kinetrack.design.surrogate import UNSEEN_FIELDS, Surrogate

    surrogate = Surrogate.load()
    assert set(UNSEEN_FIELDS) == set(UNSEEN_CHANGES)
    designs = [
        make_scenario(),
        make_scenario(link_success=0.4, failure_rate=0.002, n_robots=30),
        make_scenario(groups=[{"name": "a", "count": 12}, {"name": "b", "count": 6}]),
    ]
    for team in designs:
        for name, value in UNSEEN_CHANGES.items():
            if name == "sense_radius" and team.groups is not None:
                changed = team.replace(
                    groups=[{**g.model_dump(), "sense_radius": value} for g in team.groups]
                )
            else:
                changed = team.replace(**{name: value})
            assert surrogate.predict(changed) == surrogate.predict(team), name


def test_diagnose_names_the_settings_its_surrogate_cannot_see(cli):
    """protocol 'none' was predicted as pairwise exchange, silently; each unseen setting is
    now named with the value the factorial held (read here from the study file)."""
    import tomllib
    from importlib import resources

    study = tomllib.loads(
        (resources.files("kinetrack") / "studies" / "bundled" / "factorial.toml").read_text()
    )
    assert study["protocols"] == ["pairwise"] and study["base"]["sense_radius"] == 5.0
    code, out, _ = cli("diagnose", "--protocol", "none")
    assert code == 0
    assert "note: this design sets --protocol 'none' (its data: 'pairwise'): the surrogate " \
        "does not take that in" in out  # fmt: skip
    code, out, _ = cli("diagnose", "--n-targets", "3", "--sense-radius", "8", "--json")
    unseen = json.loads(out)["unseen"]
    assert "`n_targets` 3 (its data: 1), `sense_radius` 8 (its data: 5)" in unseen
    assert "take these in" in unseen
    for args in ((), ("--protocol", "pairwise", "--sense-radius", "5", "--duration", "50")):
        code, out, _ = cli("diagnose", *args)
        assert code == 0 and "this design sets" not in out


def test_the_diagnosis_map_says_which_settings_its_mark_assumes(tmp_path, monkeypatch):
    """The star of a design the surrogate cannot see in full is labelled with the
    settings it stands for, not only its error."""
    import matplotlib.pyplot as plt

    from kinetrack import plots
    from kinetrack.design import diagnose as diagnosis

    labels = []

    def keep(fig, path, **options):
        labels.extend(t.get_text() for ax in fig.axes if ax.get_legend() is not None
                      for t in ax.get_legend().get_texts())  # fmt: skip
        plt.close(fig)

    monkeypatch.setattr(plots, "save_figure_file", keep)
    for scenario in (make_scenario(protocol="none", n_targets=2), make_scenario()):
        labels.clear()
        diagnosis.plot_design(diagnose(scenario), tmp_path / "map.png", scenario)
        (star,) = [label for label in labels if label.startswith("design")]
        if scenario.protocol == "none":
            assert star.endswith("as if\nprotocol = pairwise, not none\nn_targets = 1, not 2")
        else:
            assert star.startswith("design (error ") and "as if" not in star


def test_diagnose_simulate_says_first_when_its_runs_will_be_long(cli, capsys, monkeypatch):
    import kinetrack.cli.run as run_cli
    from kinetrack.design.diagnose import INTERVENTIONS, applicable

    monkeypatch.setattr(run_cli, "LONG_RUN_SECONDS", 0.0)  # every simulation is "long"
    args = ("diagnose", "--duration", "10", "--replicates", "2")
    code, _, err = cli(*args)
    assert code == 0 and "note: this may take" not in err  # the surrogate runs nothing
    code, _, err = cli(*args, "--simulate")
    designs = 1 + sum(applicable(make_scenario(duration=10.0), n) for n in INTERVENTIONS)
    assert code == 0 and err.startswith("note: this may take about")
    assert f": {2 * designs} x 100 steps of 40 robots" in err  # the design and each change


def test_a_design_off_the_regime_map_is_drawn_at_its_edge_and_said():
    import matplotlib.pyplot as plt

    from kinetrack import plots

    for coverage, staleness, off in ((1e-8, 1e-16, True), (2e3, 0.5, True), (1.0, 0.3, False)):
        fig, ax = plt.subplots()
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(0.01, 50.0)
        ax.set_ylim(1e-3, 3.0)
        plots.mark_design(ax, coverage, staleness, "design")
        assert ax.get_xlim() == (0.01, 50.0) and ax.get_ylim() == (1e-3, 3.0)  # not stretched
        ((x, y),) = ax.collections[-1].get_offsets()
        assert 0.01 <= x <= 50.0 and 1e-3 <= y <= 3.0
        legend = [text.get_text() for text in ax.get_legend().get_texts()]
        assert legend == ["design (off the map)" if off else "design"]
        notes = [text.get_text() for text in ax.texts]
        assert any(f"{coverage:.2g}" in note for note in notes) == off
        plt.close(fig)


# ------------------------------------------------------------------------------- design
def test_design_says_when_nothing_reaches_the_target(seed):
    result = design(make_scenario(), 0.0005, "comm_radius", replicates=3, seed=seed)
    assert result.confirmed_value is None
    assert "does not reach" in result.message or "no comm_radius" in result.message
    with pytest.raises(ConfigError, match="target_error must be > 0 and < 1"):
        design(make_scenario(), 1.5, "n_robots")


# ------------------------------------------------------------------------------- tracks
def engine_tracks(sc, seed):
    run = Run(sc, seed, 0, 0, series=False)
    positions = [run.state.pos.copy()]
    while run.step < sc.n_steps:
        run.advance(1)
        positions.append(run.state.pos.copy())
    times = np.arange(sc.n_steps + 1) * sc.dt
    return times, np.array(positions), run.target_pos, run.metrics()


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_tracks_reproduce_the_engine(tmp_path, seed, suffix):
    sc = make_scenario(duration=40.0, n_robots=25)
    times, robots, target, metrics = engine_tracks(sc, seed)
    path = tmp_path / f"log{suffix}"
    write_tracks(path, times, robots, target, target_id="T")
    scenario, result, _ = analyze_tracks(
        path, "T", {"target_speed": 2.0, "robot_speed": 2.0}, dt=0.1, arena_side=100.0
    )
    assert scenario.n_robots == 25 and scenario.n_steps == sc.n_steps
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
    ):
        assert result.metrics[name] == pytest.approx(metrics[name], rel=1e-12, abs=1e-12), name
    assert metrics["error"] == simulate_run(sc, seed).metrics["error"]


def test_tracks_resample_uneven_logs(tmp_path, seed):
    sc = make_scenario(duration=40.0, n_robots=12)
    times, robots, target, metrics = engine_tracks(sc, seed)
    keep = np.sort(np.random.default_rng(seed).choice(len(times), len(times) // 2, replace=False))
    keep = np.union1d(keep, [0, len(times) - 1])
    path = tmp_path / "uneven.csv"
    write_tracks(path, times[keep], robots[keep], target[keep])
    scenario, result, _ = analyze_tracks(path, "target", {}, dt=0.1)
    assert scenario.n_steps == sc.n_steps
    assert 0 <= result.metrics["error"] <= 1
    assert scenario.arena_side <= 100.0


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("t,id,x\n0,a,1\n", "missing column(s) 'y'"),
        ("t,id,x,y\n0,a,1,1\n0.1,a,2,2\n0,T,1,1\n0.1,T,2,2\n", "at least 2 robots"),
        (
            "t,id,x,y\n0,a,1,1\n0.2,a,2,2\n0.1,a,3,3\n0,b,1,1\n0.2,b,1,1\n0,T,0,0\n0.2,T,1,1\n",
            "time must increase for each id: id 'a' goes from t=0.2 to t=0.1",
        ),
        (
            "t,id,x,y\n0,a,1,1\n0.1,a,,2\n0,b,1,1\n0.1,b,1,1\n0,T,0,0\n0.1,T,1,1\n",
            "column 'x' must hold finite numbers (row 3",
        ),
        ("t,id,x,y\n0,a,1,1\n0.1,a,1,2\n0,b,1,1\n0.1,b,1,1\n", "target id 'T' is not in the file"),
    ],
)
def test_bad_track_files(tmp_path, cli, text, needle):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, _, err = cli("tracks", str(path), "--target-id", "T")
    assert code == 2 and needle in err and err.count("\n") == 1


def test_tracks_cli_json(tmp_path, cli, seed):
    sc = make_scenario(duration=20.0, n_robots=10)
    times, robots, target, _ = engine_tracks(sc, seed)
    path = tmp_path / "log.csv"
    write_tracks(path, times, robots, target)
    code, out, _ = cli(
        "tracks", str(path), "--target-id", "target", "--json", "--arena-side", "100"
    )
    payload = json.loads(out)
    assert code == 0 and payload["n_robots"] == 10
    assert payload["regime"] in ("access", "staleness", "geometry")
    aoi = payload["metrics"]["aoi"]
    assert {"value", "unit"} == set(aoi) and aoi["unit"] == "s"
    scenario, result, tracks = analyze_tracks(path, "target", {}, arena_side=100.0)
    assert aoi["value"] == result.metrics["aoi"]
    assert payload["measured_speeds"]["target_speed"] == tracks.target_speed
    assert payload["settings"]["target_speed"] == tracks.target_speed
    assert payload["presence"] == [] and payload["metrics"]["present_fraction"]["value"] == 1.0
    simulated = {"turn_noise", "robot_motion", "target_motion", "replicates", "seed_key"}
    assert not simulated & (set(payload) | set(payload["settings"]))
    assert not {"mean", "se"} & {key for v in payload["metrics"].values() for key in v}


# ---------------------------------------------------------------------------- animation
def test_animate_writes_a_gif(tmp_path, cli):
    out = tmp_path / "run.gif"
    code, _, _ = cli(
        "animate", "--out", str(out), "--duration", "3", "--n-robots", "12", "--every", "6"
    )
    assert code == 0
    with Image.open(out) as image:
        assert image.format == "GIF" and image.n_frames == 5


def test_animate_refuses_more_steps_per_frame_than_the_run_has(tmp_path, cli):
    """Frames are drawn every ``every`` steps: past the run's last step there is none."""
    flags = ["--out", str(tmp_path / "run.png"), "--duration", "5", "--n-robots", "5"]
    code, _, err = cli("animate", *flags, "--every", "51")
    assert code == 2 and err == "error: --every must be in [1, 50], the run's steps (got 51)\n"
    assert not (tmp_path / "run.png").exists()
    code, _, err = cli("animate", *flags, "--every", "50")
    assert code == 0, err


def test_animate_a_simulation_on_a_map_file_and_each_map_flag_named(tmp_path, cli):
    """animate has two map flags: --map-file (a simulation's map, a scenario field) and
    --map (a log's map, with --tracks). They shared one destination, so --map-file was
    taken for --map and refused ("--map applies only with --tracks LOG")."""
    cells = np.full((50, 50), 254, np.uint8)
    cells[20:30, 20:30] = 0
    Image.fromarray(cells).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 2.0\norigin: [0, 0, 0]\n")
    flags = ["--duration", "3", "--n-robots", "6", "--out", str(tmp_path / "a.png")]
    code, out, err = cli("animate", *flags, "--map-file", tmp_path / "room.yaml")
    assert code == 0 and "still (the last frame) written to" in out, err
    code, _, err = cli("animate", *flags, "--map-file", tmp_path / "nope.yaml")
    assert code == 2 and err.startswith("error: --map-file ") and "does not exist" in err
    code, _, err = cli("animate", *flags, "--map", tmp_path / "room.yaml")
    assert code == 2 and err == "error: --map applies only with --tracks LOG\n"
    log = tmp_path / "log.csv"
    log.write_text("t,id,x,y\n0,a,1,1\n1,a,2,2\n0,b,3,3\n1,b,4,4\n0,T,5,5\n1,T,6,6\n")
    replay = ["--tracks", log, "--target-id", "T", "--out", tmp_path / "r.png"]
    code, _, err = cli("animate", *replay, "--map-file", tmp_path / "room.yaml")
    assert code == 2 and "--map-file is a simulation's map: the map of a log is --map" in err
    code, _, err = cli("animate", *replay, "--map", tmp_path / "nope.yaml")
    assert code == 2 and err.startswith("error: --map '") and "nope.yaml' does not" in err


def test_animate_writes_an_mp4_with_the_bundled_ffmpeg(tmp_path, cli):
    import imageio_ffmpeg

    out = tmp_path / "run.mp4"
    code, _, err = cli(
        "animate", "--out", str(out), "--duration", "2", "--n-robots", "5", "--every", "5"
    )
    assert code == 0, err
    frames = imageio_ffmpeg.read_frames(str(out))
    meta = next(frames)
    count = sum(1 for _ in frames)
    assert count == 4 and meta["size"] == (720, 416)
    code, _, err = cli("animate", "--out", str(tmp_path / "run.avi"))
    assert code == 2 and "--out must be a .gif or .mp4 or .png file" in err


def test_animate_png_is_the_last_frame_of_the_gif(tmp_path, cli):
    flags = ["--duration", "3", "--n-robots", "12", "--every", "6"]
    assert cli("animate", "--out", str(tmp_path / "run.gif"), *flags)[0] == 0
    code, out, err = cli("animate", "--out", str(tmp_path / "run.png"), *flags)
    assert code == 0 and "still (the last frame) written to" in out, err
    with Image.open(tmp_path / "run.gif") as gif:
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=float)
    with Image.open(tmp_path / "run.png") as still:
        assert still.format == "PNG" and still.info["Software"].startswith("matplotlib")
        picture = np.asarray(still.convert("RGB"), dtype=float)
    first = None
    with Image.open(tmp_path / "run.gif") as gif:
        first = np.asarray(gif.convert("RGB"), dtype=float)
    assert picture.shape == last.shape
    # the GIF holds 64 colours; the still is exact: close to the last frame, not the first
    assert np.abs(picture - last).mean() < np.abs(picture - first).mean()
    assert np.abs(picture - last).mean() < 6


def test_animation_shows_the_engines_own_error(seed):
    """Under constant_velocity the drawn error is the engine's (estimator applied)."""
    from kinetrack.animation.simulation import record_frames

    sc = make_scenario(duration=20.0, estimator="constant_velocity", prior="briefed")
    frames = record_frames(sc, seed, every=10)
    series = simulate(sc, replicates=1, seed=seed, series=True)[1]
    steps = np.arange(10, sc.n_steps + 1, 10)
    chosen = series.set_index("step").loc[steps]
    np.testing.assert_array_equal(frames["error"], chosen["error"].to_numpy())
    np.testing.assert_array_equal(frames["aoi"], chosen["aoi"].to_numpy())


def test_the_legend_does_not_cover_the_arena(seed):
    from kinetrack.animation.simulation import _figure, record_frames

    sc = make_scenario(duration=2.0)
    fig, _, _ = _figure(sc, record_frames(sc, seed, every=10), dpi=80)
    fig.canvas.draw()
    arena = fig.axes[0].get_window_extent()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends and not any(arena.overlaps(g.get_window_extent()) for g in legends)


def test_surrogate_rebuild_command(tmp_path, cli, monkeypatch):
    """The command that rebuilds the shipped surrogate works and its output loads; its
    studies go beside --out, not into the directory it was started from."""
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    out = tmp_path / "built" / "surrogate.json"
    code, stdout, _ = cli("surrogate", "--out", out, "--replicates", "1", "--workers", "2")
    assert code == 0 and "surrogate written" in stdout
    assert f"its studies in {tmp_path / 'built' / 'surrogate-store'}" in stdout
    assert (tmp_path / "built" / "surrogate-store" / "factorial" / "results.parquet").exists()
    assert not list(elsewhere.iterdir())  # nothing written where it was started
    rebuilt = Surrogate.load(out)
    shipped = Surrogate.load()
    assert set(rebuilt.data) == set(shipped.data)
    assert rebuilt.data["replicates"] == 1
    assert len(rebuilt.data["factorial_points"]["coverage"]) == 256
    prediction = rebuilt.predict(make_scenario())
    assert 0 <= prediction.error <= 1 and prediction.aoi > 0
    # one replicate is noisier, but it describes the same physics as the shipped one
    assert prediction.error == pytest.approx(shipped.predict(make_scenario()).error, abs=0.1)


def test_tracks_with_datetime_times_equal_seconds(tmp_path, seed):
    sc = make_scenario(duration=10.0, n_robots=6)
    times, robots, target, _ = engine_tracks(sc, seed)
    seconds = tmp_path / "seconds.csv"
    write_tracks(seconds, times, robots, target)
    frame = pd.read_csv(seconds)
    start = pd.Timestamp("2026-03-01T12:00:00Z")
    frame["t"] = (start + pd.to_timedelta(frame["t"], unit="s")).dt.strftime(
        "%Y-%m-%dT%H:%M:%S.%fZ"
    )
    stamped = tmp_path / "stamped.csv"
    frame.to_csv(stamped, index=False)
    frame["t"] = pd.to_datetime(frame["t"])
    native = tmp_path / "native.parquet"
    frame.to_parquet(native)
    settings = {"target_speed": 2.0, "robot_speed": 2.0}
    want = analyze_tracks(seconds, "target", settings, dt=0.1, arena_side=100.0)[1].metrics
    for path in (stamped, native):
        got = analyze_tracks(path, "target", settings, dt=0.1, arena_side=100.0)[1].metrics
        assert got == pytest.approx(want, rel=1e-12, nan_ok=True)


def test_tracks_messages_show_values_plainly(tmp_path, cli):
    path = tmp_path / "bad.csv"
    path.write_text("t,id,x,y\n0,a,nan,1\n1,a,2,2\n")
    code, _, err = cli("tracks", path, "--target-id", "a")
    assert code == 2 and "has nan" in err and "np." not in err


def test_tracks_refuse_boolean_columns(tmp_path, cli):
    path = tmp_path / "bools.csv"
    path.write_text("t,id,x,y\n0,a,True,1\n1,a,False,2\n")
    code, _, err = cli("tracks", path, "--target-id", "a")
    assert code == 2 and "column 'x' must hold numbers, not booleans" in err


def test_tracks_too_long_for_memory_are_refused(tmp_path, cli):
    path = tmp_path / "long.csv"
    rows = [f"{t},{i},1,1" for i in "abc" for t in (0, 1e10)]
    path.write_text("t,id,x,y\n" + "\n".join(rows) + "\n")
    code, _, err = cli("tracks", path, "--target-id", "a")
    assert code == 2 and "needs about" in err and "--dt" in err
