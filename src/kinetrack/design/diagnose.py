"""Diagnosis and inverse design: the paper's design procedure as a tool.

Place a design on the (Lambda, X) map, name the limit that binds, and rank the paper's
interventions by their predicted gain (surrogate), optionally confirmed by simulation.

The limit is chosen in the paper's sequential order:

1. **access** when Lambda is below the access band's upper edge: the upper end of the 95%
   bootstrap interval of the factorial's access inflection (the construction of the
   paper's band [0.226, 0.597]); information does not reach the team;
2. **geometry** when X >= 1: during one AoI the target moves farther than the arena's
   diagonal, so held estimates are decorrelated from the target and error saturates near
   e_inf (in the geometry sweep pairwise error is within 15% of e_inf from X ~ 1.4);
3. **staleness** otherwise: information arrives but ages while the target moves.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from kinetrack import theory
from kinetrack.config import ConfigError, Scenario
from kinetrack.design.surrogate import Prediction, Surrogate, fitted_settings

REASONS = {
    "access": "coverage Lambda = {lam:.3g} is below {edge:.3g}, the upper edge of the access "
    "band: too few encounters for observations to spread beyond the robots that "
    "sensed them",
    "geometry": "staleness X = {x:.3g} >= {xgeo:g}: in one AoI the target moves farther than "
    "the arena diagonal, so estimates are decorrelated and error saturates towards "
    "e_inf = {einf:.3f}; more communication has diminishing returns",
    "staleness": "coverage Lambda = {lam:.3g} is past the access band (>= {edge:.3g}) but "
    "information ages: X = {x:.3g} of the arena diagonal passes during one AoI",
}

# The paper's interventions, and two for the options beyond it, as changes to a scenario.
INTERVENTIONS: dict[str, dict[str, Any]] = {
    "+25% robots": {"limit": ("access", "staleness"), "scale": ("n_robots", 1.25)},
    "+25% communication radius": {"limit": ("access", "staleness"), "scale": ("comm_radius", 1.25)},
    "-25% arena side": {"limit": ("access",), "scale": ("arena_side", 0.75)},
    "2x sensing radius": {"limit": ("staleness", "geometry"), "scale": ("sense_radius", 2.0)},
    "+25% robot speed": {"limit": ("staleness", "geometry"), "scale": ("robot_speed", 1.25)},
    "constant-velocity prediction": {
        "limit": ("staleness", "geometry"),
        "set": ("estimator", "constant_velocity"),
    },
    "add a relay group": {"limit": ("access", "staleness"), "relays": (0.25, 0.5, 2.0)},
    "raise link success": {"limit": ("access", "staleness"), "links": 2.0},
}
"""``scale``: multiply a field (every group's, for a team of groups); ``set``: set one;
``relays``: add a group of ``share`` x N robots (at least 1) at ``speed`` x v_r with
``radius`` x r_c (the largest in the team); ``links``: multiply ``link_success`` (capped
at 1; offered only when links are lossy)."""

RELAY_GROUP = "relays"


def applicable(scenario: Scenario, name: str) -> bool:
    """Whether an intervention changes this design (``raise link success`` needs p < 1)."""
    return "links" not in INTERVENTIONS[name] or scenario.link_success < 1.0


def _team_groups(scenario: Scenario) -> list[dict[str, Any]]:
    return [g.model_dump() for g in scenario.team_groups]


def _with_groups(scenario: Scenario, groups: list[dict[str, Any]]) -> Scenario:
    return scenario.replace(groups=groups, n_robots=sum(g["count"] for g in groups))


def apply_intervention(scenario: Scenario, name: str) -> Scenario:
    """The design after one named intervention (validated)."""
    spec = INTERVENTIONS[name]
    if "relays" in spec:
        share, speed, radius = spec["relays"]
        groups = _team_groups(scenario)
        names = {g["name"] for g in groups}
        label = next(
            f"{RELAY_GROUP}{i or ''}"
            for i in range(len(names) + 1)
            if f"{RELAY_GROUP}{i or ''}" not in names
        )
        relay = {
            **groups[0],
            "name": label,
            "count": max(1, int(round(share * scenario.n_robots))),
            "robot_speed": speed * scenario.robot_speed,
            "comm_radius": radius * scenario.max_comm_radius,
            "robot_motion": "crw",
        }
        return _with_groups(scenario, [*groups, relay])
    if "links" in spec:
        return scenario.replace(link_success=min(1.0, scenario.link_success * spec["links"]))
    if "scale" in spec:
        field_name, factor = spec["scale"]
        if scenario.groups is not None and field_name != "arena_side":
            groups = _team_groups(scenario)
            for group in groups:
                if field_name == "n_robots":
                    group["count"] = max(group["count"] + 1, int(round(group["count"] * factor)))
                else:
                    group[field_name] *= factor
            return _with_groups(scenario, groups)
        value = getattr(scenario, field_name) * factor
        if field_name == "n_robots":
            value = max(scenario.n_robots + 1, int(round(value)))
        return scenario.replace(**{field_name: value})
    field_name, value = spec["set"]
    return scenario.replace(**{field_name: value})


def binding_limit(coverage: float, staleness: float, access_edge: float) -> str:
    """Which limit binds at (Lambda, X) (see the module docstring)."""
    if coverage < access_edge:
        return "access"
    if staleness >= theory.GEOMETRY_STALENESS:
        return "geometry"
    return "staleness"


@dataclass
class Intervention:
    """One intervention's predicted (and, if simulated, measured) effect on error."""

    name: str
    addresses: list[str]
    predicted_error: float
    predicted_gain: float
    simulated_error: float | None = None
    simulated_gain: float | None = None
    simulated_gain_se: float | None = None
    note: str = ""
    simulated_gain_interval: tuple[float, float] | None = None
    within_noise: bool | None = None


@dataclass
class Diagnosis:
    """A design on the regime map, its binding limit and ranked interventions."""

    scenario: dict[str, Any]
    coverage: float
    aoi: float
    aoi_source: str
    staleness: float
    error: float
    error_low: float
    error_high: float
    error_source: str
    gamma: float
    limit: str
    reason: str
    interventions: list[Intervention] = field(default_factory=list)
    simulated_error: float | None = None
    simulated_error_se: float | None = None
    outside_data: str = ""
    unseen: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


Z_TWO_SIDED_90 = 1.6448536269514722


def simulate_runs(scenario: Scenario, replicates: int, seed: int):
    """The runs of one design (replicates 0..replicates-1: common seeds)."""
    from kinetrack.engine.simulate import simulate

    return simulate(scenario, replicates=replicates, seed=seed)


def simulate_mean(scenario: Scenario, replicates: int, seed: int) -> tuple[float, float, float]:
    """Mean error, its standard error and mean AoI of ``replicates`` runs."""
    runs = simulate_runs(scenario, replicates, seed)
    se = float(runs["error"].std(ddof=1) / math.sqrt(replicates)) if replicates > 1 else math.nan
    return float(runs["error"].mean()), se, float(runs["aoi"].mean())


def paired_gain(before, after) -> tuple[float, float, tuple[float, float], bool]:
    """Gain in mean error of ``after`` over ``before`` (per-replicate errors on common
    seeds): the mean of the paired differences, its standard error, its 90% interval and
    whether that interval holds 0 (the gain is within noise)."""
    import numpy as np

    differences = np.asarray(before, float) - np.asarray(after, float)
    gain = float(differences.mean())
    if differences.size < 2:
        return gain, math.nan, (math.nan, math.nan), True
    se = float(differences.std(ddof=1) / math.sqrt(differences.size))
    interval = (gain - Z_TWO_SIDED_90 * se, gain + Z_TWO_SIDED_90 * se)
    return gain, se, interval, bool(interval[0] <= 0.0 <= interval[1])


def diagnose(
    scenario: Scenario,
    *,
    aoi: float | None = None,
    simulate: bool = False,
    replicates: int = 10,
    seed: int = 2026,
    surrogate: Surrogate | None = None,
) -> Diagnosis:
    """Place a design on the regime map, name the limit that binds, rank interventions.

    Parameters
    ----------
    scenario : the design (N, L, r_c, v_r, v_t, r_s, motion, estimator, ...)
    aoi : a measured AoI [s] (else predicted by the Gamma model, or simulated)
    simulate : measure AoI and error by simulation, and confirm every intervention
    replicates, seed : for the simulations

    Examples
    --------
    >>> from kinetrack import make_scenario
    >>> from kinetrack.design.diagnose import diagnose
    >>> result = diagnose(make_scenario(n_robots=20, arena_side=150.0))  # the surrogate
    >>> result.limit, round(result.coverage, 3)
    ('access', 0.279)
    >>> len(result.interventions) > 0
    True
    """
    if aoi is not None and not aoi > 0:
        raise ConfigError(f"aoi must be > 0 (got {aoi})")
    surrogate = surrogate or Surrogate.load()
    edge = surrogate.access_band["interval_high"]
    sim_error = sim_se = None
    if simulate:
        base_runs = simulate_runs(scenario, replicates, seed)
        sim_error = float(base_runs["error"].mean())
        sim_se = float(base_runs["error"].std(ddof=1) / math.sqrt(replicates))
        sim_aoi = float(base_runs["aoi"].mean())
        aoi = sim_aoi if aoi is None else aoi
        source = "simulated" if aoi == sim_aoi else "measured"
    else:
        source = "measured" if aoi is not None else "Gamma model"
    base: Prediction = surrogate.predict(scenario, aoi)
    limit = binding_limit(base.coverage, base.staleness, edge)
    reason = REASONS[limit].format(
        lam=base.coverage,
        edge=edge,
        x=base.staleness,
        einf=theory.GEOMETRY_ERROR,
        xgeo=theory.GEOMETRY_STALENESS,
    )
    result = Diagnosis(
        scenario.model_dump(),
        base.coverage,
        base.aoi,
        source,
        base.staleness,
        base.error,
        base.error_low,
        base.error_high,
        "surrogate" if scenario.occupancy is None else MAP_CAVEAT,
        base.gamma,
        limit,
        reason,
        simulated_error=sim_error,
        simulated_error_se=sim_se,
        outside_data=surrogate.outside_data(base.coverage, base.staleness, scenario.duration),
        unseen=surrogate.unseen(scenario),
    )
    before = surrogate.predict(scenario)  # like for like: both from the Gamma model
    fitted_sensing = fitted_settings(surrogate.data["built_from"]["crw"])["sense_radius"]
    for name, spec in INTERVENTIONS.items():
        if not applicable(scenario, name):
            continue
        changed = apply_intervention(scenario, name)
        after = surrogate.predict(changed)
        note = ""
        if "scale" in spec and spec["scale"][0] == "sense_radius":
            note = (
                f"r_s was fixed ({fitted_sensing:g} m) when the surrogate was fitted: it "
                "cannot see this gain"
            )
        item = Intervention(
            name, list(spec["limit"]), after.error, before.error - after.error, note=note
        )
        if simulate:  # common seeds: the gain is the mean of paired differences
            runs = simulate_runs(changed, replicates, seed)
            item.simulated_error = float(runs["error"].mean())
            gain, se, interval, noise = paired_gain(base_runs["error"], runs["error"])
            item.simulated_gain, item.simulated_gain_se = gain, se
            item.simulated_gain_interval, item.within_noise = interval, noise
        result.interventions.append(item)
    key = (lambda i: -i.simulated_gain) if simulate else (lambda i: -i.predicted_gain)
    result.interventions.sort(key=key)
    return result


def regime_points(surrogate: Surrogate | None = None):
    """The factorial's condition means shipped with the surrogate (for the regime map)."""
    import pandas as pd

    surrogate = surrogate or Surrogate.load()
    return pd.DataFrame(surrogate.data["factorial_points"])


def regime_of(coverage: float, staleness: float) -> str:
    """The binding limit at (Lambda, X) on the shipped surrogate's access band."""
    return binding_limit(coverage, staleness, Surrogate.load().access_band["interval_high"])


MAP_CAVEAT = (
    "surrogate, fitted on empty arenas: on a map it sees coverage over the free area and "
    "d_max, not walls that block sight or paths (`simulate` measures them)"
)


def plot_design(result: Diagnosis, path: str | Path, scenario: Scenario | None = None) -> Path:
    """Write the regime map with the design marked (PNG); a design on a map (``scenario``
    with obstacles) shows its floor plan in the corner, with coverage over its free area."""
    import matplotlib.pyplot as plt

    from kinetrack import plots
    from kinetrack.plots.maps import floor_inset

    surrogate = Surrogate.load()
    band = surrogate.access_band
    fig, ax = plt.subplots(figsize=(6, 4.4), constrained_layout=True)
    plots.regime_map(
        regime_points(),
        (band["interval_low"], band["interval_high"]),
        ax=ax,
        title=f"Diagnosis: this design is {result.limit}-limited",
    )
    label = f"design (error {result.error:.2f})"
    unseen = surrogate.unseen_settings(scenario) if scenario is not None else []
    if unseen:  # the mark is where the surrogate puts it, not where the design is
        label = f"design (error {result.error:.2f}) as if\n" + "\n".join(
            f"{name} = {fit}, not {value}" for name, value, fit in unseen
        )
    plots.mark_design(ax, result.coverage, result.staleness, label)
    grid = scenario.occupancy if scenario is not None else None
    if grid is not None:
        sight = ", line of sight" if scenario.line_of_sight else ""
        floor_inset(
            ax, grid.occupied, grid.resolution, f"map (free area {grid.free_area:.0f} m²{sight})"
        )
    plots.save_figure_file(fig, Path(path), dpi=plots.PNG_DPI)
    plt.close(fig)
    return Path(path)
