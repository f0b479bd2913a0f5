"""Plain-numpy twin of a replay in which robots come and go (docs/model.md section 12).

Written from the rules, not from the engine: presence is decided time by time with
``searchsorted`` on each robot's samples, the team is the whole set of ids at every step
with a boolean mask of who is present, and the exchange works on all-pairs matrices.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from kinetrack.config import Scenario
from naive import NumpyStreams, derived, freshest, link_draw


def grid_and_presence(samples: dict[str, np.ndarray], target: str, dt: float, max_gap: float):
    """Grid times and the (steps + 1, N) presence mask, robots in file order.

    ``samples`` maps an id to its (M, 3) rows ``t, x, y``."""
    t_target = samples[target][:, 0]
    steps = int(math.floor((t_target[-1] - t_target[0]) / dt + 1e-9))
    grid = t_target[0] + np.arange(steps + 1) * dt
    robots = [key for key in samples if key != target]
    tol = 1e-9 * dt
    present = np.zeros((steps + 1, len(robots)), dtype=bool)
    for r, key in enumerate(robots):
        t = samples[key][:, 0]
        inside = (grid >= t[0] - tol) & (grid <= t[-1] + tol)
        after = np.searchsorted(t, grid, side="right")  # first sample later than each time
        before = after - 1
        ok = (before >= 0) & (after < t.size)
        pause = np.zeros(grid.size, dtype=bool)
        pause[ok] = t[after[ok]] - t[before[ok]] > max_gap
        on_sample = np.zeros(grid.size, dtype=bool)
        near = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
        on_sample |= np.abs(t[near] - grid) <= tol
        near = np.clip(near - 1, 0, t.size - 1)
        on_sample |= np.abs(t[near] - grid) <= tol
        present[:, r] = inside & (~pause | on_sample)
    return grid, robots, present


def replay(
    sc: Scenario,
    samples: dict[str, np.ndarray],
    target: str,
    max_gap: float = 2.0,
    seed: int = 2026,
) -> tuple[dict[str, float], np.ndarray]:
    """Metrics and the (steps, 4) series (AoI, error, informed, present shares) of a
    replay of ``samples`` under ``sc``'s radii, protocol, estimator and prior (``sc``'s
    dt, arena and duration must be the replay's)."""
    dt = sc.dt
    grid, robots, present = grid_and_presence(samples, target, dt, max_gap)
    steps, n = grid.size - 1, len(robots)
    every = np.concatenate(list(samples.values()))
    low = every[:, 1:].min(axis=0)
    side = sc.arena_side

    def path(key):
        s = samples[key]
        xy = np.column_stack([np.interp(grid, s[:, 0], s[:, 1]), np.interp(grid, s[:, 0], s[:, 2])])
        return np.clip(xy - low, 0, side)

    tpos = path(target)
    tvel = np.zeros_like(tpos)
    tvel[1:] = np.diff(tpos, axis=0) / dt
    tvel[0] = tvel[1]
    pos = np.stack([path(key) for key in robots], axis=1)  # (steps + 1, N, 2)
    streams = NumpyStreams(seed, 0, 0)
    facts = derived(sc)
    tau = facts["tau_fresh"]
    est = np.zeros((n, 4))
    stamp = np.full(n, -1)
    hops = np.zeros(n, dtype=int)
    if sc.prior == "briefed":
        est[:, :2], est[:, 2:], stamp[:] = tpos[0], tvel[0], 0
    elif sc.prior == "uniform":
        est[:, :2] = streams.prior.uniform(0, side, (n, 1, 2))[:, 0]
        stamp[:] = 0
    obs = streams.observation.standard_normal((steps, n, 1, 2)) if sc.obs_noise > 0 else None
    key = int(streams.link_key())
    first = steps - facts["window"] + 1
    rc2 = sc.comm_radius**2
    eye = np.eye(n, dtype=bool)
    prev_close = np.zeros((n, n), dtype=bool)
    rows, series = [], []
    for k in range(1, steps + 1):
        here = present[k]
        both = here[:, None] & here[None, :] & ~eye
        p = pos[k]
        seen = here & (np.linalg.norm(p - tpos[k], axis=1) <= sc.sense_radius)
        fix = np.broadcast_to(tpos[k], (n, 2)).copy()
        if obs is not None:
            fix = np.clip(fix + sc.obs_noise * obs[k - 1, :, 0], 0, side)
        est[seen, :2], est[seen, 2:], stamp[seen], hops[seen] = fix[seen], tvel[k], k, 0
        close = both & ((((p[:, None] - p[None]) ** 2).sum(-1)) <= rc2)
        links = close.copy()
        if sc.link_success < 1:
            for i, j in zip(*np.nonzero(np.triu(close)), strict=True):
                links[i, j] = links[j, i] = link_draw(key, k, int(i), int(j)) < sc.link_success
        src = np.arange(n)
        if sc.protocol == "pairwise":
            src = freshest(stamp, links)
        elif sc.protocol == "flood":
            _, label = connected_components(csr_matrix(links), directed=False)
            src = freshest(stamp, label[:, None] == label[None, :])
        elif sc.protocol == "oracle":
            src = freshest(stamp, both | eye)
        moved = src != np.arange(n)
        est, hops = est[src].copy(), np.where(moved, hops[src] + 1, hops)
        stamp = stamp[src]
        age = k - np.maximum(stamp, 0)
        held = stamp >= 0
        guess = est[:, :2].copy()
        if sc.estimator == "constant_velocity":
            guess = np.clip(guess + est[:, 2:] * (age * dt)[:, None], 0, side)
        off = np.linalg.norm(guess - tpos[k], axis=1) / facts["d_max"]
        e = np.where(held, off, sc.uninformed_error)
        onsets = int(np.triu(close & ~prev_close).sum())
        m = int(here.sum())
        informed = stamp > 0
        if m:
            series.append((age[here].mean() * dt, e[here].mean(), informed[here].mean(), m / n))
        else:
            series.append((math.nan, math.nan, math.nan, 0.0))
        if k >= first:
            rows.append(
                dict(
                    m=m,
                    error=e[here].mean() if m else 0.0,
                    age=age[here].mean() if m else 0.0,
                    informed=informed[here].mean() if m else 0.0,
                    fresh=(age[here] * dt <= tau * (1 + 1e-12)).mean() if m else 0.0,
                    neighbors=2 * np.triu(close).sum() / m if m else 0.0,
                    onset_share=2 * onsets / m if m else 0.0,
                    onsets=onsets,
                    pair_steps=m * (m - 1) / 2,
                    err_held=e[here & held].sum(),
                    held=(here & held).sum(),
                    age_held=age[here & held].sum(),
                    n_informed=(here & informed).sum(),
                    hops=hops[here & informed].sum(),
                    relayed=(here & informed & (hops > 0)).sum(),
                )
            )
        prev_close = close
    return _summary(sc, rows, n, facts), np.array(series)


def _summary(sc, rows, n, facts):
    tot = {key: sum(r[key] for r in rows) for key in rows[0]}
    w = sum(1 for r in rows if r["m"])
    share = tot["m"] / (len(rows) * n)
    aoi = tot["age"] * sc.dt / w
    nan = math.nan
    return {
        "error": tot["error"] / w,
        "error_informed": tot["err_held"] / tot["held"] if tot["held"] else nan,
        "aoi": aoi,
        "aoi_informed": tot["age_held"] * sc.dt / tot["held"] if tot["held"] else nan,
        "informed_fraction": tot["informed"] / w,
        "fresh_fraction": tot["fresh"] / w,
        "neighbors": tot["neighbors"] / w,
        "encounter_rate": tot["onset_share"] / (w * sc.dt),
        "pair_encounter_rate": (
            tot["onsets"] / (tot["pair_steps"] * sc.dt) if tot["pair_steps"] else nan
        ),
        "coverage": share * n * math.pi * sc.comm_radius**2 / facts["area"],
        "staleness": sc.target_speed * aoi / facts["d_max"],
        "hops_mean": tot["hops"] / tot["n_informed"] if tot["n_informed"] else nan,
        "relayed_fraction": tot["relayed"] / tot["n_informed"] if tot["n_informed"] else nan,
        "present_fraction": share,
    }
