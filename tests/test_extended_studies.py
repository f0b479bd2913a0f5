"""The studies beyond the paper: common seeds, the bundled study files, model readings,
a kept worker pool, the design tools with the options, and ``reproduce --extended``."""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET

import pandas as pd
import pytest
from PIL import Image

from kinetrack.cli import main
from kinetrack.config import ConfigError, make_scenario
from kinetrack.studies.catalog import EXTENDED_STUDIES, get_study, reading_variant
from kinetrack.studies.executors import LocalExecutor
from kinetrack.studies.runner import run_study
from kinetrack.studies.spec import make_study


def _lossy_study(seed, common):
    data = {
        "name": "lossy",
        "seed": seed,
        "replicates": 3,
        "base": {"n_robots": 12, "duration": 30.0, "arena_side": 60.0},
        "grid": {"link_success": [1.0, 0.2]},
    }
    if common:
        data["common_seeds"] = ["link_success"]
    return make_study(data)


def test_common_seeds_share_draws_across_the_listed_field(tmp_path, seed):
    shared = run_study(_lossy_study(seed, True), tmp_path / "a", workers=1, progress=False)
    assert shared["seed_condition"].tolist() == [0] * len(shared)
    pivot = shared.pivot(index="replicate", columns="link_success", values="onsets")
    assert (pivot[1.0] == pivot[0.2]).all()  # contacts are geometric: same trajectories
    assert shared.groupby("replicate")["seed_key"].nunique().eq(1).all()
    apart = run_study(_lossy_study(seed, False), tmp_path / "b", workers=1, progress=False)
    assert "seed_condition" not in apart
    pivot = apart.pivot(index="replicate", columns="link_success", values="onsets")
    assert not pivot[1.0].equals(pivot[0.2])


def test_common_seeds_keep_old_fingerprints_and_name_unknown_fields(seed):
    plain = _lossy_study(seed, False)
    assert "common_seeds" not in plain.canonical()
    with pytest.raises(ConfigError, match="common_seeds must list scenario fields.*link_success"):
        make_study({**plain.canonical(), "common_seeds": ["link_sucess"]})


def test_extended_studies_are_bundled_and_valid():
    for name in EXTENDED_STUDIES:
        study = get_study(name)
        assert study.name == name and study.n_runs > 0
    assert get_study("link-loss").contacts and get_study("contacts").contacts
    conditions = get_study("heterogeneous").expand()
    by_arena: dict[float, set] = {}
    for condition in conditions:
        scenario = condition.scenario
        assert scenario.n_robots == 20
        by_arena.setdefault(scenario.arena_side, set()).add(round(scenario.coverage, 5))
    assert all(len(values) == 1 for values in by_arena.values())  # fixed footprint
    assert len(by_arena) == 7


def test_reading_variants():
    factorial = get_study("factorial")
    briefed = reading_variant(factorial, "briefed")
    assert briefed.name == "factorial-briefed" and briefed.base["prior"] == "briefed"
    flood = reading_variant(get_study("factorial-lawnmower"), "flood")
    assert flood.protocols == ("flood",) and flood.base["robot_motion"] == "lawnmower"
    assert reading_variant(factorial, "uninformed") is factorial
    with pytest.raises(ConfigError, match="reading must be one of .*did you mean 'uniform'"):
        reading_variant(factorial, "unifrom")


def _pid(_):
    return os.getpid()


def test_kept_pool_serves_several_maps_and_closes():
    """The second map runs in the first map's pool. Which of its workers takes which task
    is up to the OS, so the check is that every task ran in one of the pool's own
    processes, not that each worker took some."""
    with LocalExecutor(2, keep_alive=True) as pool:
        first = set(pool.map_unordered(_pid, range(8)))
        live = pool._live
        second = set(pool.map_unordered(_pid, range(8)))
        assert pool._live is live and live is not None
        workers = set(live._processes)  # the pool's process ids
        assert 1 <= len(workers) <= 2 and os.getpid() not in workers
        assert first | second <= workers
    assert pool._live is None
    plain = LocalExecutor(2)
    list(plain.map_unordered(_pid, range(4)))
    assert plain._live is None


# ---- design tools with the options ----------------------------------------------------------
GROUPS = [
    {"name": "scouts", "count": 16, "robot_speed": 3.0, "comm_radius": 6.0},
    {"name": "relays", "count": 4, "robot_speed": 1.0, "comm_radius": 15.0},
]


def test_surrogate_knows_groups_links_and_rendezvous():
    from kinetrack.design.surrogate import Surrogate

    surrogate = Surrogate.load()
    base = make_scenario({})
    assert surrogate.predict(base.replace(robot_motion="rendezvous")).gamma == pytest.approx(
        surrogate.predict(base).gamma
    )
    lossy = [surrogate.predict(base.replace(link_success=p)).aoi for p in (1.0, 0.1, 0.01)]
    assert lossy == sorted(lossy) and lossy[2] > 1.5 * lossy[0]
    one = base.replace(groups=[{"name": "team", "count": 40}])
    assert surrogate.predict(one).aoi == pytest.approx(surrogate.predict(base).aoi, rel=1e-12)
    mixed = make_scenario({"groups": GROUPS, "arena_side": 120.0})
    assert surrogate.predict(mixed).coverage == pytest.approx(mixed.coverage)


def test_interventions_for_groups_and_links():
    from kinetrack.design.diagnose import applicable, apply_intervention, diagnose
    from kinetrack.design.inverse import with_value

    mixed = make_scenario({"groups": GROUPS, "link_success": 0.1})
    more = apply_intervention(mixed, "+25% robots")
    assert [g.count for g in more.groups] == [20, 5] and more.n_robots == 25
    relay = apply_intervention(mixed, "add a relay group")
    assert [g.name for g in relay.groups] == ["scouts", "relays", "relays1"]
    assert relay.groups[-1].comm_radius == pytest.approx(30.0) and relay.n_robots == 25
    assert apply_intervention(mixed, "raise link success").link_success == pytest.approx(0.2)
    assert not applicable(make_scenario({}), "raise link success")
    names = [i.name for i in diagnose(make_scenario({})).interventions]
    assert "add a relay group" in names and "raise link success" not in names
    names = [i.name for i in diagnose(mixed).interventions]
    assert "raise link success" in names
    sized = with_value(mixed, "n_robots", 9)
    assert [g.count for g in sized.groups] == [16, 9] and sized.n_robots == 25


def test_diagnose_cli_reads_groups_and_simulates(cli, tmp_path):
    config = tmp_path / "team.toml"
    config.write_text(
        "arena_side = 120.0\nduration = 40.0\nlink_success = 0.2\n"
        + "".join(
            f'[[groups]]\nname = "{g["name"]}"\ncount = {g["count"]}\n'
            f"robot_speed = {g['robot_speed']}\ncomm_radius = {g['comm_radius']}\n"
            for g in GROUPS
        )
    )
    code, out, _ = cli("diagnose", "--config", config, "--simulate", "--replicates", "2")
    assert code == 0
    assert "add a relay group" in out and "raise link success" in out and "simulated" in out


# ---- reproduce --extended ----------------------------------------------------------------
EXTENDED_FIGURES = (
    "heterogeneous_access",
    "multi_target",
    "link_loss",
    "rendezvous_effect",
    "contact_gaps",
    "gamma_paths",
    "readings",
    "obstacles",
    "obstacles_regime_map",
)
EXTENDED_TABLES = (
    "heterogeneous_bands",
    "multi_target_error",
    "bandwidth_coupling",
    "link_loss",
    "rendezvous_effect",
    "rendezvous_range",
    "contact_times",
    "gamma_paths",
    "readings",
    "obstacles_bands",
    "line_of_sight_cost",
    "obstacles_onset_rates",
)


@pytest.fixture
def extended_report(quick_extended_report):
    """The session's ``reproduce --quick --extended`` (tests/conftest.py); read only."""
    return quick_extended_report


def test_extended_report_has_every_section_file_and_number(extended_report):
    for name in EXTENDED_FIGURES:
        with Image.open(extended_report / "figures" / f"{name}.png") as image:
            image.verify()
        assert ET.parse(extended_report / "figures" / f"{name}.svg").getroot().tag.endswith("svg")
    for name in EXTENDED_TABLES:
        assert len(pd.read_csv(extended_report / "tables" / f"{name}.csv")) > 0
        assert (extended_report / "tables" / f"{name}.md").read_text().startswith("|")
    md = (extended_report / "report.md").read_text()
    titles = ("Mixed teams", "Several targets", "Lossy links", "Rendezvous", "Contacts", "Caves")
    for title in titles:
        assert f"## {title}" in md
    assert "## The paper's conclusions under other model readings" in md
    assert "## Access limit" in md  # the paper's sections stay
    coupling = pd.read_csv(extended_report / "tables" / "bandwidth_coupling.csv")
    single = coupling[coupling["n_targets"] == 1]
    assert (single["difference"] == 0).all()  # one target: a bandwidth of 1 changes nothing
    readings = pd.read_csv(extended_report / "tables" / "readings.csv")
    assert set(readings["reading"]) == {"uninformed", "briefed", "uniform", "flood"}
    links = pd.read_csv(extended_report / "tables" / "link_loss.csv")
    perfect = links[links["link_success"] == 1.0]
    assert (perfect["rate_measured"] == perfect["rate_geometric"]).all()
    stores = {p.name for p in (extended_report / "store").iterdir()}
    assert "factorial-lawnmower-flood-quick" in stores and "contacts-quick" in stores
    sight = pd.read_csv(extended_report / "tables" / "line_of_sight_cost.csv")
    assert (sight.loc[sight["map_name"] == "open", "difference"] == 0).all()  # no walls
    assert (sight.loc[sight["map_name"] != "open", "difference"] >= -0.05).all()
    rates = pd.read_csv(extended_report / "tables" / "obstacles_onset_rates.csv")
    cave = rates[rates["layout"].str.startswith("cave")]
    assert (cave["box_factor"] < cave["box_factor_square"] - 0.1).all()  # walls thin pairs
    assert ((rates["ratio_measured"] - 1).abs() < 0.35).all()


def test_analyze_finds_contact_logs(extended_report, tmp_path):
    stores = extended_report / "store"
    copy = tmp_path / "link-loss"
    shutil.copytree(stores / "link-loss-quick", copy)
    with pytest.raises(SystemExit) as info:
        main(["analyze", str(copy), "--out", str(tmp_path / "r")])
    assert info.value.code == 0
    assert "## Lossy links" in (tmp_path / "r" / "report.md").read_text()


def test_partial_extended_stores_say_what_they_lack(extended_report, tmp_path):
    import kinetrack
    from kinetrack.analysis.options import AnalysisOptions
    from kinetrack.report import build_report
    from kinetrack.studies.store import load_contacts

    stores = extended_report / "store"
    tables = {n: kinetrack.load_results(stores / f"{n}-quick").iloc[:2] for n in EXTENDED_STUDIES}
    logs = {n: load_contacts(stores / f"{n}-quick") for n in ("link-loss", "contacts")}
    partial = {n: f"{len(t)} runs" for n, t in tables.items()}
    options = AnalysisOptions(n_boot=20)
    report = build_report(tables, tmp_path / "r", options=options, partial=partial, contacts=logs)
    skipped = [w for w in report.warnings if "skipped on partial data" in w]
    assert skipped and (tmp_path / "r" / "report.md").exists()
    assert "Not enough finished runs" in (tmp_path / "r" / "report.md").read_text()
    broken = {"rendezvous": tables["rendezvous"].drop(columns="robot_motion")}
    with pytest.raises(KeyError):  # a complete store's failure is a bug, and says so
        build_report(broken, tmp_path / "s", options=options)
