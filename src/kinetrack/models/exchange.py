"""Sensing and exchange protocols (docs/model.md section 3).

A robot's estimate is a row of ``estimate`` (N, 4): held target position x, y [m] and
observed target velocity vx, vy [m/s]; ``stamp`` (N,) int64 is the step index at which
that information was sensed, ``-1`` when the robot holds no estimate.

Every protocol is synchronous: a robot's choice is made from the estimates as they stood
after sensing, through ``source`` (N,) int64, the robot whose estimate it adopts (itself
when it keeps its own), and :func:`adopt` then copies all choices at once. Ties in stamp
keep the robot's own estimate; among other robots the lowest index wins.
"""

from __future__ import annotations

from numba import njit

from kinetrack.config import PROTOCOLS

PROTOCOL_CODES = {name: code for code, name in enumerate(PROTOCOLS)}
PAIRWISE, FLOOD, NONE, ORACLE = (PROTOCOL_CODES[p] for p in ("pairwise", "flood", "none", "oracle"))


@njit(cache=True, error_model="numpy")
def sense(
    pos,
    target_x,
    target_y,
    target_vx,
    target_vy,
    sense_radius,
    step,
    estimate,
    stamp,
    noise_row,
    obs_noise,
    side,
):
    """Robots within ``sense_radius`` of the target observe it now (stamp = ``step``).

    ``noise_row`` (N, 2) holds standard normals, used when ``obs_noise > 0`` [m]; a noisy
    fix is clipped to the arena.
    """
    r2 = sense_radius * sense_radius
    for i in range(pos.shape[0]):
        dx = pos[i, 0] - target_x
        dy = pos[i, 1] - target_y
        if dx * dx + dy * dy <= r2:
            ex, ey = target_x, target_y
            if obs_noise > 0.0:
                ex = min(max(ex + obs_noise * noise_row[i, 0], 0.0), side)
                ey = min(max(ey + obs_noise * noise_row[i, 1], 0.0), side)
            estimate[i, 0] = ex
            estimate[i, 1] = ey
            estimate[i, 2] = target_vx
            estimate[i, 3] = target_vy
            stamp[i] = step


@njit(cache=True, error_model="numpy", inline="always")
def offer(receiver, best, source, giver, giver_stamp):
    """Pairwise rule: ``receiver`` (holding ``best``, chosen from ``source``) considers
    ``giver``'s estimate stamped ``giver_stamp``; returns the new ``(best, source)``.

    Scalars only: numba keeps array reference counting around calls that take arrays,
    which costs several times the comparison itself in the pair loop.
    """
    if giver_stamp > best:
        return giver_stamp, giver
    if giver_stamp == best and source != receiver and giver < source:
        return best, giver
    return best, source


@njit(cache=True, error_model="numpy")
def reset_sources(stamp, source, best):
    """Every robot starts out keeping its own estimate."""
    for i in range(stamp.shape[0]):
        source[i] = i
        best[i] = stamp[i]


@njit(cache=True, error_model="numpy")
def choose_in_groups(group, stamp, source, best_stamp, best_robot):
    """Each robot takes the freshest estimate of its group (flood: component; oracle: all).

    ``group`` (N,) gives a group label in ``0..N-1``; ``best_stamp``/``best_robot`` are
    (N,) work arrays. Ties keep the robot's own; else the lowest index with that stamp.
    """
    n = stamp.shape[0]
    for g in range(n):
        best_stamp[g] = -2
        best_robot[g] = -1
    for i in range(n):
        g = group[i]
        if stamp[i] > best_stamp[g]:
            best_stamp[g] = stamp[i]
            best_robot[g] = i
    for i in range(n):
        g = group[i]
        source[i] = i if stamp[i] >= best_stamp[g] else best_robot[g]


@njit(cache=True, error_model="numpy")
def adopt(source, estimate, stamp, gathered, gathered_stamp, changed):
    """Apply all choices at once: robot ``i`` copies robot ``source[i]``'s estimate.

    Gathers first, then scatters, so that nobody relays what it received this step.
    ``gathered`` (N, 4), ``gathered_stamp`` (N,) and ``changed`` (N,) are work arrays.
    Returns the number of robots whose estimate changed.
    """
    count = 0
    for i in range(source.shape[0]):
        j = source[i]
        if j != i:
            changed[count] = i
            gathered_stamp[count] = stamp[j]
            for c in range(4):
                gathered[count, c] = estimate[j, c]
            count += 1
    for u in range(count):
        i = changed[u]
        stamp[i] = gathered_stamp[u]
        for c in range(4):
            estimate[i, c] = gathered[u, c]
    return count
