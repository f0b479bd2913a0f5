"""Plain-numpy reference implementation of docs/model.md sections 1 to 6, for the tests.

Written independently of the compiled engine: all-pairs distance matrices instead of a
cell list, scipy connected components for ``flood``, ``np.interp`` along explicit polyline
vertices for the lawnmower. It consumes the same draw plan (``kinetrack.random``), so the
two implementations fed the same seed must agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from kinetrack.config import Scenario
from kinetrack.random import RunStreams


def reflect(pos: np.ndarray, vel: np.ndarray, side: float) -> None:
    """Mirror positions into the box and flip the normal velocity component, in place."""
    for axis in (0, 1):
        low = pos[:, axis] < 0
        pos[low, axis] = -pos[low, axis]
        vel[low, axis] = -vel[low, axis]
        high = pos[:, axis] > side
        pos[high, axis] = 2 * side - pos[high, axis]
        vel[high, axis] = -vel[high, axis]


def crw(pos, heading, xi, speed, sc: Scenario):
    heading = heading + sc.turn_noise * math.sqrt(sc.dt) * xi
    vel = speed * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    pos = pos + vel * sc.dt
    reflect(pos, vel, sc.arena_side)
    return pos, np.arctan2(vel[:, 1], vel[:, 0])


def lawnmower_vertices(axis, offset, forward, sc: Scenario) -> np.ndarray:
    """Vertices of one robot's closed cycle (forward polyline then back)."""
    side, spacing = sc.arena_side, 2 * sc.sense_radius
    lanes = []
    c = offset
    while c <= side + 1e-12:
        lanes.append(c)
        c += spacing
    pts = []
    up = forward > 0
    for c in lanes:
        a, b = (0.0, side) if up else (side, 0.0)
        pts += [(a, c), (b, c)]
        up = not up
    pts = np.array(pts)
    if axis == 1:
        pts = pts[:, ::-1]
    return np.concatenate([pts, pts[-2::-1]])


def lawnmower_at(vertices, phase, arc):
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = (phase + arc) % cum[-1]
    return np.array([np.interp(s, cum, vertices[:, 0]), np.interp(s, cum, vertices[:, 1])])


def target_path(sc: Scenario, rng: np.random.Generator, steps: int):
    side, step = sc.arena_side, sc.target_speed * sc.dt
    start = rng.uniform(0, side, 2)
    h = rng.uniform(0, 2 * math.pi)
    turns = rng.standard_normal(steps)
    way = rng.uniform(0, side, (steps + 1, 2)) if sc.target_motion == "waypoint" else None
    p = start.copy()
    pos, vel = [p.copy()], []
    goal = 0
    if way is not None:
        h = math.atan2(way[0, 1] - p[1], way[0, 0] - p[0])
    vel.append(sc.target_speed * np.array([math.cos(h), math.sin(h)]))
    for k in range(steps):
        if way is not None:
            d = way[goal] - p
            if math.hypot(*d) <= step:
                p = way[goal].copy()
                goal += 1
                d = way[goal] - p
                h = math.atan2(d[1], d[0])
            else:
                h = math.atan2(d[1], d[0])
                p = p + step * np.array([math.cos(h), math.sin(h)])
            v = sc.target_speed * np.array([math.cos(h), math.sin(h)])
        else:
            if sc.target_motion == "crw":
                h += sc.turn_noise * math.sqrt(sc.dt) * turns[k]
            v = sc.target_speed * np.array([[math.cos(h), math.sin(h)]])
            q = p[None, :] + v * sc.dt
            reflect(q, v, side)
            p, v = q[0], v[0]
            h = math.atan2(v[1], v[0])
        pos.append(p.copy())
        vel.append(v)
    return np.array(pos), np.array(vel)


def freshest(stamp: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Source each robot adopts given a boolean (N, N) matrix of whom it may copy."""
    n = len(stamp)
    offered = np.where(candidates, stamp[None, :], -(10**9))
    best = offered.argmax(axis=1)  # first (lowest) index among the freshest
    take = offered[np.arange(n), best] > stamp
    return np.where(take, best, np.arange(n))


def derived(sc: Scenario) -> dict[str, float]:
    """Steps, window, freshness threshold, d_max and area from the raw fields, written
    here from docs/model.md rather than taken from the Scenario's own properties."""
    steps = int(round(sc.duration / sc.dt))
    window = min(steps, max(1, math.ceil(round(sc.steady_fraction * steps, 9))))
    tau = sc.tau_fresh if sc.tau_fresh is not None else sc.sense_radius / sc.target_speed
    return {
        "steps": steps,
        "window": window,
        "tau_fresh": tau,
        "d_max": math.hypot(sc.arena_side, sc.arena_side),
        "area": sc.arena_side * sc.arena_side,
    }


def run(sc: Scenario, seed=2026, condition=0, replicate=0, series=False):
    """Simulate one run; returns a metrics dict (and the series array if asked)."""
    streams = RunStreams.for_run(seed, condition, replicate)
    facts = derived(sc)
    steps = facts["steps"]
    tpos, tvel = target_path(sc, streams.target, steps)
    n, side = sc.n_robots, sc.arena_side
    rng = streams.robot_init
    if sc.robot_motion == "crw":
        pos = rng.uniform(0, side, (n, 2))
        heading = rng.uniform(0, 2 * math.pi, n)
    else:
        axis = rng.integers(0, 2, n)
        offset = rng.uniform(0, min(2 * sc.sense_radius, side), n)
        forward = np.where(rng.integers(0, 2, n) == 1, 1, -1)
        frac = rng.random(n)
        verts = [lawnmower_vertices(axis[i], offset[i], forward[i], sc) for i in range(n)]
        lengths = [np.linalg.norm(np.diff(v, axis=0), axis=1).sum() for v in verts]
        phase = frac * np.array(lengths)
        pos = np.array([lawnmower_at(verts[i], phase[i], 0.0) for i in range(n)])
    est = np.zeros((n, 4))
    stamp = np.full(n, -1)
    if sc.prior == "briefed":
        est[:, :2], est[:, 2:], stamp[:] = tpos[0], tvel[0], 0
    elif sc.prior == "uniform":
        est[:, :2] = streams.prior.uniform(0, side, (n, 2))
        stamp[:] = 0
    turns = streams.robot_turn.standard_normal((steps, n)) if sc.robot_motion == "crw" else None
    obs = streams.observation.standard_normal((steps, n, 2)) if sc.obs_noise > 0 else None
    first = steps - facts["window"] + 1
    d_max = facts["d_max"]
    rows = []
    out = []
    eye = np.eye(n, dtype=bool)
    rc = sc.comm_radius
    prev_close = (((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1) <= rc * rc) & ~eye
    for k in range(1, steps + 1):
        if sc.robot_motion == "crw":
            pos, heading = crw(pos, heading, turns[k - 1], sc.robot_speed, sc)
        else:
            pos = np.array(
                [lawnmower_at(verts[i], phase[i], sc.robot_speed * k * sc.dt) for i in range(n)]
            )
        t = tpos[k]
        seen = np.linalg.norm(pos - t, axis=1) <= sc.sense_radius
        fix = np.broadcast_to(t, (n, 2)).copy()
        if obs is not None:
            fix = np.clip(fix + sc.obs_noise * obs[k - 1], 0, side)
        est[seen, :2], est[seen, 2:], stamp[seen] = fix[seen], tvel[k], k
        d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
        close = (d2 <= rc * rc) & ~eye
        if sc.protocol == "pairwise":
            src = freshest(stamp, close)
        elif sc.protocol == "flood":
            _, label = connected_components(csr_matrix(close), directed=False)
            src = freshest(stamp, label[:, None] == label[None, :])
        elif sc.protocol == "oracle":
            src = freshest(stamp, np.ones((n, n), dtype=bool))
        else:
            src = np.arange(n)
        est, stamp = est[src].copy(), stamp[src].copy()
        # measure
        age = k - np.maximum(stamp, 0)
        held = stamp >= 0
        guess = est[:, :2].copy()
        if sc.estimator == "constant_velocity":
            guess = np.clip(guess + est[:, 2:] * (age * sc.dt)[:, None], 0, side)
        e = np.where(held, np.linalg.norm(guess - t, axis=1) / d_max, sc.uninformed_error)
        onsets = int(np.triu(close & ~prev_close).sum())
        if k >= first:
            rows.append(
                dict(
                    error=e.mean(),
                    err_held=e[held].sum(),
                    held=held.sum(),
                    age=age.sum(),
                    age_held=age[held].sum(),
                    informed=(stamp > 0).sum(),
                    fresh=(age * sc.dt <= facts["tau_fresh"] * (1 + 1e-12)).sum(),
                    pairs=np.triu(close).sum(),
                    onsets=onsets,
                )
            )
        out.append((age.mean() * sc.dt, e.mean(), (stamp > 0).mean()))
        prev_close = close
    return _summary(sc, rows, facts), (np.array(out) if series else None)


def _summary(sc: Scenario, rows, facts):
    n = sc.n_robots
    m = len(rows)
    tot = {key: sum(r[key] for r in rows) for key in rows[0]}
    secs = m * sc.dt
    aoi = tot["age"] * sc.dt / (m * n)
    return {
        "error": tot["error"] / m,
        "error_informed": tot["err_held"] / tot["held"] if tot["held"] else math.nan,
        "aoi": aoi,
        "aoi_informed": tot["age_held"] * sc.dt / tot["held"] if tot["held"] else math.nan,
        "informed_fraction": tot["informed"] / (m * n),
        "fresh_fraction": tot["fresh"] / (m * n),
        "neighbors": 2 * tot["pairs"] / (m * n),
        "encounter_rate": 2 * tot["onsets"] / (n * secs),
        "pair_encounter_rate": tot["onsets"] / (n * (n - 1) / 2 * secs) if n > 1 else math.nan,
        "coverage": n * math.pi * sc.comm_radius**2 / facts["area"],
        "staleness": sc.target_speed * aoi / facts["d_max"],
    }
