"""Analyses of runs on maps (docs/model.md section 16): the lemma's onset rate on the
free area with the finite-box factor measured on each map."""

from __future__ import annotations

import math

import pandas as pd

from kinetrack import theory
from kinetrack.maps import bundled_map


def map_geometry(runs: pd.DataFrame) -> pd.DataFrame:
    """Per run, the free area ``free_area`` [m^2] and the measured finite-box factor
    ``box_factor`` (:meth:`kinetrack.maps.OccupancyMap.box_factor`) of its bundled map at
    its r_c, with ``box_factor_square`` the empty square's. Rows without a map (or with
    ``open``) take the empty square for both. Needs ``arena_side`` and ``comm_radius``,
    and ``map_name``/``map_seed`` where maps were used."""
    out = runs.copy()
    names = out["map_name"] if "map_name" in out else pd.Series(None, index=out.index)
    seeds = out["map_seed"] if "map_seed" in out else pd.Series(0, index=out.index)
    keys = pd.DataFrame(
        {"name": names, "seed": seeds.fillna(0), "side": out["arena_side"], "r": out["comm_radius"]}
    )
    found: dict[tuple, tuple[float, float]] = {}
    for key in keys.drop_duplicates().itertuples(index=False):
        name, seed, side, radius = key
        grid = None if not isinstance(name, str) else bundled_map(name, side, int(seed))
        if grid is None or not grid.occupied.any():
            found[tuple(key)] = (side * side, float(theory.finite_box_factor(radius, side)))
        else:
            found[tuple(key)] = (grid.free_area, grid.box_factor(radius))
    values = [found[tuple(key)] for key in keys.itertuples(index=False)]
    out["free_area"] = [area for area, _ in values]
    out["box_factor"] = [factor for _, factor in values]
    out["box_factor_square"] = theory.finite_box_factor(out["comm_radius"], out["arena_side"])
    return out


def onset_rate_check(runs: pd.DataFrame, by: str = "layout", min_robots: int = 2) -> pd.DataFrame:
    """Per ``by``: the measured pair onset rate over the lemma on the free area,
    ``8 v r_c / (pi A_free)``, times the measured box factor (``ratio_measured``) and
    times the empty square's (``ratio_square``): the median over runs with at least
    ``min_robots`` robots, and the pooled rate ratio. Needs :func:`map_geometry`'s
    columns, ``pair_encounter_rate``, ``robot_speed`` and ``n_robots``.

    Examples
    --------
    >>> from kinetrack.analysis.maps import map_geometry, onset_rate_check
    >>> from kinetrack.studies import load_results
    >>> runs = map_geometry(load_results("report/store/obstacles-quick"))
    >>> rates = onset_rate_check(runs, by="map_name")
    >>> rates["map_name"].tolist(), "ratio_measured" in rates
    (['cave', 'office', 'open'], True)
    """
    rows = []
    for value, part in runs[runs["n_robots"] >= min_robots].groupby(by, sort=True):
        lemma = 8.0 * part["robot_speed"] * part["comm_radius"] / (math.pi * part["free_area"])
        measured = part["pair_encounter_rate"]
        rows.append(
            {
                by: value,
                "runs": len(part),
                "box_factor": float(part["box_factor"].mean()),
                "box_factor_square": float(part["box_factor_square"].mean()),
                "rate_over_lemma": float(measured.sum() / lemma.sum()),
                "ratio_measured": float((measured / (lemma * part["box_factor"])).median()),
                "ratio_square": float((measured / (lemma * part["box_factor_square"])).median()),
            }
        )
    return pd.DataFrame(rows)


def map_grids(runs: pd.DataFrame) -> dict[str, tuple]:
    """The grid of every bundled map in ``runs``: ``{map_name: (occupied, resolution)}``
    (the first map_seed and arena_side each was run with), for floor plans."""
    grids = {}
    for name, part in runs.groupby("map_name", sort=False):
        first = part.iloc[0]
        seed = int(first["map_seed"]) if "map_seed" in part else 0
        grid = bundled_map(str(name), float(first["arena_side"]), seed)
        grids[str(name)] = (grid.occupied, grid.resolution)
    return grids
