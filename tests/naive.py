"""Plain-numpy reference implementation of docs/model.md sections 1 to 6, for the tests.

Written independently of the compiled engine: all-pairs distance matrices instead of a
cell list, scipy connected components for ``flood``, ``np.interp`` along explicit polyline
vertices for the lawnmower. It consumes the same draw plan (``kinetrack.random``) from
numpy's own ``SeedSequence.spawn`` (:class:`NumpyStreams`, not the engine's compiled
seeding), so the two implementations fed the same seed must agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

import naive_maps as walls  # the tests folder is on sys.path (conftest.py)
from kinetrack.config import Scenario


class NumpyStreams:
    """The run's streams as docs/model.md section 8 states them: the children of
    ``SeedSequence(seed, spawn_key=(condition, replicate))``, made by numpy's ``spawn``;
    each stream a ``default_rng`` of its child, and the link key the first 64-bit word
    of child 5."""

    def __init__(self, seed: int, condition: int, replicate: int) -> None:
        children = np.random.SeedSequence(seed, spawn_key=(condition, replicate)).spawn(6)
        self.robot_init, self.robot_turn, self.target, self.prior, self.observation = (
            np.random.default_rng(child) for child in children[:5]
        )
        self._link = children[5]

    def link_key(self) -> np.uint64:
        return self._link.generate_state(1, np.uint64)[0]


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
    start = pos
    pos = pos + vel * sc.dt
    reflect(pos, vel, sc.arena_side)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    grid = walls.grid_of(sc)
    for i in range(pos.shape[0]) if grid is not None else ():  # off obstacles
        pos[i], heading[i] = walls.bounce(grid, sc.arena_side, start[i], pos[i], heading[i])
    return pos, heading


def lawnmower_vertices(axis, offset, forward, sc: Scenario, sense_radius=None) -> np.ndarray:
    """Vertices of one robot's closed cycle (forward polyline then back)."""
    side = sc.arena_side
    spacing = 2 * (sc.sense_radius if sense_radius is None else sense_radius)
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
    side, step, grid = sc.arena_side, sc.target_speed * sc.dt, walls.grid_of(sc)
    start = rng.uniform(0, side, 2) if grid is None else walls.sample_free(grid, rng, 1)[0]
    h = rng.uniform(0, 2 * math.pi)
    turns = rng.standard_normal(steps)
    way, count = None, steps + 1
    if sc.target_motion == "waypoint":
        way = walls.sample_free(grid, rng, count) if grid else rng.uniform(0, side, (count, 2))
    visible = lambda first, p: walls.next_visible(grid, way, first, p)  # noqa: E731
    p = start.copy()
    pos, vel = [p.copy()], []
    goal = visible(0, p) if way is not None else 0
    if way is not None and goal >= 0:
        h = math.atan2(way[goal, 1] - p[1], way[goal, 0] - p[0])
    vel.append(sc.target_speed * np.array([math.cos(h), math.sin(h)]))
    for k in range(steps):
        if way is not None and goal < 0:
            v = np.zeros(2)  # nothing left in sight: it waits
        elif way is not None:
            d = way[goal] - p
            if math.hypot(*d) <= step:
                p = way[goal].copy()
                goal = visible(goal + 1, p)
                d = way[goal] - p
                h = math.atan2(d[1], d[0])
            else:
                h = math.atan2(d[1], d[0])
                p = p + step * np.array([math.cos(h), math.sin(h)])
            if goal >= 0:
                v = sc.target_speed * np.array([math.cos(h), math.sin(h)])
            else:
                v = np.zeros(2)
        else:
            if sc.target_motion == "crw":
                h += sc.turn_noise * math.sqrt(sc.dt) * turns[k]
            v = sc.target_speed * np.array([[math.cos(h), math.sin(h)]])
            q = p[None, :] + v * sc.dt
            reflect(q, v, side)
            h = math.atan2(v[0, 1], v[0, 0])
            if grid is not None:
                q[0], h = walls.bounce(grid, side, p, q[0], h)
                v = sc.target_speed * np.array([[math.cos(h), math.sin(h)]])
            p, v = q[0], v[0]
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
        **walls.free_space(walls.grid_of(sc)),  # on a map: d_max and area of its free space
    }


MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def link_draw(key: int, step: int, a: int, b: int) -> float:
    """The link-success hash of docs/model.md, in Python integers."""
    low, high = min(a, b), max(a, b)
    z = _mix((key + GOLDEN * step) & MASK)
    z = _mix(z ^ low)
    z = _mix(z ^ ((high * GOLDEN) & MASK))
    return (z >> 11) * 2.0**-53


def team_of(sc: Scenario) -> list[dict]:
    """One dict per robot: its group index and per-robot fields, group by group."""
    if sc.groups is None:
        groups = [
            dict(
                count=sc.n_robots, robot_speed=sc.robot_speed, sense_radius=sc.sense_radius,
                comm_radius=sc.comm_radius, robot_motion=sc.robot_motion,
                failure_rate=sc.failure_rate,
            )
        ]  # fmt: skip
    else:
        groups = [g.model_dump() for g in sc.groups]
    return [dict(g, group=index) for index, g in enumerate(groups) for _ in range(g["count"])]


def run(sc: Scenario, seed=2026, condition=0, replicate=0, series=False):
    """Simulate one run; returns a metrics dict (and the series array if asked)."""
    result = simulate(sc, seed, condition, replicate)
    return result["metrics"], (result["series"] if series else None)


def simulate(sc: Scenario, seed=2026, condition=0, replicate=0) -> dict:
    """One run: ``metrics``, ``series`` (steps, 3), ``contacts`` (list of ``(i, j,
    start_step, end_step)``, end -1 when open) and ``hop_counts`` (window histogram)."""
    streams = NumpyStreams(seed, condition, replicate)
    facts = derived(sc)
    steps = facts["steps"]
    n_targets = sc.n_targets
    paths = [target_path(sc, streams.target, steps) for _ in range(n_targets)]
    tpos = np.stack([p for p, _ in paths])  # (K, steps + 1, 2)
    tvel = np.stack([v for _, v in paths])
    robots = team_of(sc)
    n, side = len(robots), sc.arena_side
    speed = np.array([r["robot_speed"] for r in robots])
    r_s = np.array([r["sense_radius"] for r in robots])
    r_c = np.array([r["comm_radius"] for r in robots])
    motion = np.array([r["robot_motion"] for r in robots])
    group = np.array([r["group"] for r in robots])
    rng = streams.robot_init
    walk = (motion == "crw") | (motion == "rendezvous")
    mow = motion == "lawnmower"
    pos = np.zeros((n, 2))
    heading = np.zeros(n)
    grid = walls.grid_of(sc)
    sight = grid is not None and sc.line_of_sight
    if walk.any():
        pos = rng.uniform(0, side, (n, 2)) if grid is None else walls.sample_free(grid, rng, n)
        heading = rng.uniform(0, 2 * math.pi, n)
    verts, phase = {}, {}
    if mow.any():
        axis = rng.integers(0, 2, n)
        offset = rng.uniform(0, np.minimum(2 * r_s, side), n)
        forward = np.where(rng.integers(0, 2, n) == 1, 1, -1)
        frac = rng.random(n)
        for i in np.flatnonzero(mow):
            verts[i] = lawnmower_vertices(axis[i], offset[i], forward[i], sc, r_s[i])
            length = np.linalg.norm(np.diff(verts[i], axis=0), axis=1).sum()
            phase[i] = frac[i] * length
            pos[i] = lawnmower_at(verts[i], phase[i], 0.0)
    est = np.zeros((n, n_targets, 4))
    stamp = np.full((n, n_targets), -1)
    hops = np.zeros((n, n_targets), dtype=int)
    if sc.prior == "briefed":
        est[:, :, :2], est[:, :, 2:], stamp[:] = tpos[:, 0], tvel[:, 0], 0
    elif sc.prior == "uniform":
        est[:, :, :2] = streams.prior.uniform(0, side, (n, n_targets, 2))
        stamp[:] = 0
    turns = streams.robot_turn.standard_normal((steps, n)) if walk.any() else None
    obs = (
        streams.observation.standard_normal((steps, n, n_targets, 2)) if sc.obs_noise > 0 else None
    )
    key = int(streams.link_key())
    meet = np.array(sc.rendezvous_point or (side / 2, side / 2))
    first = steps - facts["window"] + 1
    d_max = facts["d_max"]
    tau = facts["tau_fresh"]
    rows, out = [], []
    eye = np.eye(n, dtype=bool)
    reach2 = np.minimum(r_c[:, None], r_c[None, :]) ** 2
    prev_close = (((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1) <= reach2) & ~eye
    contacts, open_at = [], {}
    for i, j in zip(*np.nonzero(np.triu(prev_close)), strict=True):
        open_at[(i, j)] = len(contacts)
        contacts.append([i, j, 0, -1])
    hop_counts = np.zeros(steps + 1)
    fails_at = failure_times(sc, robots, seed, condition, replicate)
    for k in range(1, steps + 1):
        alive = k * sc.dt < fails_at  # a robot works while its failure time is ahead
        # 1. move, robot by robot (a failed one stays put)
        new = pos.copy()
        for i in range(n):
            if not alive[i]:
                continue
            if motion[i] == "lawnmower":
                new[i] = lawnmower_at(verts[i], phase[i], speed[i] * k * sc.dt)
                continue
            if motion[i] == "rendezvous":
                held = stamp[i] >= 0
                fresh = np.any(held & (((k - 1) - stamp[i]) * sc.dt <= tau * (1 + 1e-12)))
                gap = meet - pos[i]
                dist = math.hypot(*gap)
                if fresh and dist > r_c[i] / 2:
                    h = math.atan2(gap[1], gap[0])
                    travel = min(speed[i] * sc.dt, dist)
                    new[i] = np.clip(
                        pos[i] + travel * np.array([math.cos(h), math.sin(h)]), 0, side
                    )
                    heading[i] = h
                    continue
            p, h = crw(pos[i : i + 1], heading[i : i + 1], turns[k - 1, i : i + 1], speed[i], sc)
            new[i], heading[i] = p[0], h[0]
        pos = new
        # 2. sense
        for t in range(n_targets):
            target = tpos[t, k]
            seen = (np.linalg.norm(pos - target, axis=1) <= r_s) & alive
            for i in np.flatnonzero(seen) if sight else ():
                seen[i] = walls.clear(grid.occupied, grid.resolution, pos[i], target)
            fix = np.broadcast_to(target, (n, 2)).copy()
            if obs is not None:
                fix = np.clip(fix + sc.obs_noise * obs[k - 1, :, t], 0, side)
            est[seen, t, :2], est[seen, t, 2:] = fix[seen], tvel[t, k]
            stamp[seen, t], hops[seen, t] = k, 0
        # 3. exchange
        d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
        close = (d2 <= reach2) & ~eye & alive[:, None] & alive[None, :]
        for pair, index in list(open_at.items()):
            if not close[pair]:
                contacts[index][3] = k
                del open_at[pair]
        for i, j in zip(*np.nonzero(np.triu(close & ~prev_close)), strict=True):
            open_at[(i, j)] = len(contacts)
            contacts.append([i, j, k, -1])
        links = close.copy()
        if sc.link_success < 1:
            for i, j in zip(*np.nonzero(np.triu(close)), strict=True):
                ok = link_draw(key, k, int(i), int(j)) < sc.link_success
                links[i, j] = links[j, i] = ok
        if sight:
            links &= walls.sight_matrix(grid.occupied, grid.resolution, pos, links)
        src = np.tile(np.arange(n)[:, None], (1, n_targets))
        if sc.protocol in ("pairwise", "flood", "oracle"):
            if sc.protocol == "pairwise":
                allowed = links
            elif sc.protocol == "flood":
                _, label = connected_components(csr_matrix(links), directed=False)
                allowed = label[:, None] == label[None, :]
            else:
                allowed = (alive[:, None] & alive[None, :]) | eye
            for t in range(n_targets):
                src[:, t] = freshest(stamp[:, t], allowed)
        if sc.bandwidth is not None:
            for i in range(n):
                offered = [t for t in range(n_targets) if src[i, t] != i]
                if len(offered) > sc.bandwidth:
                    gain = {t: stamp[src[i, t], t] - stamp[i, t] for t in offered}
                    keep = sorted(offered, key=lambda t: (-gain[t], t))[: sc.bandwidth]
                    for t in offered:
                        if t not in keep:
                            src[i, t] = i
        columns = np.arange(n_targets)[None, :]
        moved = src != np.arange(n)[:, None]
        est = est[src, columns].copy()
        stamp_new = stamp[src, columns]
        hops = np.where(moved, hops[src, columns] + 1, hops)
        stamp = stamp_new
        # measure
        age = k - np.maximum(stamp, 0)  # (N, K)
        held = stamp >= 0
        guess = est[:, :, :2].copy()
        if sc.estimator == "constant_velocity":
            guess = np.clip(guess + est[:, :, 2:] * (age * sc.dt)[:, :, None], 0, side)
        dist = np.linalg.norm(guess - tpos[None, :, k], axis=2) / d_max
        e = np.where(held, dist, sc.uninformed_error)
        onsets = int(np.triu(close & ~prev_close).sum())
        # only working robots are measured: drop the others' rows
        e, age, held, stamp_now, hops_now = (
            e[alive],
            age[alive],
            held[alive],
            stamp[alive],
            hops[alive],
        )
        informed = stamp_now > 0
        working = int(alive.sum())
        nobody = math.nan  # a step's mean over no working robot
        if k >= first:
            for h in hops_now[informed]:
                hop_counts[h] += 1
            row = dict(  # the step's team means over the working robots ...
                error=e.mean() if working else sc.uninformed_error,
                age=age.mean() if working else nobody,
                informed_share=informed.mean() if working else 0.0,
                fresh_share=(age * sc.dt <= tau * (1 + 1e-12)).mean() if working else 0.0,
                neighbors=2 * np.triu(close).sum() / working if working else nobody,
                onset_share=2 * onsets / working if working else nobody,
                # ... and pooled counts
                working=working,
                working_pairs=working * (working - 1) // 2,
                err_held=e[held].sum(),
                held=held.sum(),
                age_held=age[held].sum(),
                informed=informed.sum(),
                onsets=onsets,
                hops=hops_now[informed].sum(),
                relayed=(informed & (hops_now > 0)).sum(),
            )
            for t in range(n_targets):
                row[f"error_target_{t}"] = e[:, t].mean() if working else sc.uninformed_error
                row[f"age_target_{t}"] = age[:, t].mean() if working else nobody
            in_group = group[alive]
            for g in range(group.max() + 1):
                row[f"error_g{g}"] = e[in_group == g].sum()
                row[f"age_g{g}"] = age[in_group == g].sum()
                row[f"informed_g{g}"] = informed[in_group == g].sum()
                row[f"working_g{g}"] = (in_group == g).sum() * n_targets
            rows.append(row)
        if working:
            out.append((age.mean() * sc.dt, e.mean(), informed.mean()))
        else:
            out.append((math.nan, sc.uninformed_error, 0.0))
        prev_close = close
    return {
        "metrics": _summary(sc, rows, facts, n),
        "series": np.array(out),
        "contacts": [tuple(int(v) for v in c) for c in contacts],
        "hop_counts": hop_counts,
    }


def failure_times(sc: Scenario, robots, seed, condition, replicate) -> np.ndarray:
    """Each robot's failure time [s] (docs/model.md, "Robot failures"): unit exponentials
    for all N from the run's seed sequence's spawn child 6, over the robot's rate (never,
    for rate 0)."""
    rates = np.array([r.get("failure_rate", 0.0) for r in robots])
    if not (rates > 0).any():
        return np.full(len(robots), math.inf)
    child = np.random.SeedSequence(seed, spawn_key=(condition, replicate, 6))
    unit = np.random.default_rng(child).standard_exponential(len(robots))
    return np.array([u / r if r > 0 else math.inf for u, r in zip(unit, rates, strict=True)])


def _summary(sc: Scenario, rows, facts, n):
    """Window averages of the steps' team means (those over no working robot left out,
    but for the error and the informed and fresh shares, which count such a step as
    uninformed), and pooled ratios of the counts."""
    m = len(rows)
    tot = {key: sum(r[key] for r in rows) for key in rows[0]}
    mean = lambda key: float(np.nanmean([r[key] for r in rows]))  # noqa: E731
    with_robots = [r for r in rows if r["working"]]
    per = lambda a, b: a / b if b else math.nan  # noqa: E731
    aoi = mean("age") * sc.dt if with_robots else math.nan
    metrics = {
        "error": tot["error"] / m,
        "error_informed": per(tot["err_held"], tot["held"]),
        "aoi": aoi,
        "aoi_informed": per(tot["age_held"] * sc.dt, tot["held"]),
        "informed_fraction": tot["informed_share"] / m,
        "fresh_fraction": tot["fresh_share"] / m,
        "neighbors": mean("neighbors") if with_robots else math.nan,
        "encounter_rate": mean("onset_share") / sc.dt if with_robots else math.nan,
        "pair_encounter_rate": per(tot["onsets"], tot["working_pairs"] * sc.dt),
        "coverage": sum(math.pi * r["comm_radius"] ** 2 for r in team_of(sc)) / facts["area"],
        "staleness": sc.target_speed * aoi / facts["d_max"],
        "hops_mean": per(tot["hops"], tot["informed"]),
        "relayed_fraction": per(tot["relayed"], tot["informed"]),
        "alive_fraction": tot["working"] / (m * n),
    }
    if sc.n_targets > 1:
        for t in range(sc.n_targets):
            metrics[f"error_target_{t}"] = tot[f"error_target_{t}"] / m
            metrics[f"aoi_target_{t}"] = (
                mean(f"age_target_{t}") * sc.dt if with_robots else math.nan
            )
    for g, spec in enumerate(sc.groups or ()):
        entries = tot[f"working_g{g}"]
        metrics[f"error_{spec.name}"] = per(tot[f"error_g{g}"], entries)
        metrics[f"aoi_{spec.name}"] = per(tot[f"age_g{g}"] * sc.dt, entries)
        metrics[f"informed_fraction_{spec.name}"] = per(tot[f"informed_g{g}"], entries)
    return metrics
