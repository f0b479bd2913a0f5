"""Sensing and exchange protocols (docs/model.md section 3), for K targets.

Robot ``i``'s estimate of target ``t`` is ``value[t, i]`` (x, y [m], observed vx, vy
[m/s]) with ``stamp[t, i]`` (int64), the step at which it was sensed (``-1``: none), and
``hops[t, i]``, the handovers since it was sensed (lineage; docs/model.md, "Lineage").
Target-major arrays keep each target's loop over robots contiguous, as for one target.

Every protocol is synchronous: a robot's choice is made from the estimates as they stood
after sensing, through ``source`` (K, N) int64, the storage slot whose estimate it adopts
(itself when it keeps its own), and :func:`adopt` then copies all choices at once. Ties in
stamp keep the robot's own estimate; among other robots the lowest robot id wins
(``robot_id`` maps storage slots to ids; the engine may keep robots in cell order).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from kinetrack.codes import ProtocolCode
from kinetrack.models.sight import segment_clear

PAIRWISE, FLOOD, NONE, ORACLE = (int(member) for member in ProtocolCode)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@njit(cache=True, error_model="numpy", inline="always")
def _mix(z):
    """splitmix64's finaliser: a bijective avalanche of one uint64."""
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, error_model="numpy", inline="always")
def link_draw(key, step, id_a, id_b):
    """Uniform number in [0, 1) for the link between robots ``id_a`` and ``id_b`` at
    ``step``: a counter-based hash of (run key, step, lower id, higher id), so it does not
    depend on the order in which pairs are visited, and draws from no random stream."""
    low = min(id_a, id_b)
    high = max(id_a, id_b)
    z = _mix(key + _GOLDEN * np.uint64(step))
    z = _mix(z ^ np.uint64(low))
    z = _mix(z ^ (np.uint64(high) * _GOLDEN))
    return np.float64(z >> _S11) * _UNIT


@njit(cache=True, error_model="numpy")
def _contacts_delivered(key, low, high, first_step, last_step, link_success, out):
    for c in range(low.shape[0]):
        out[c] = False
        for step in range(first_step[c], last_step[c] + 1):
            if link_draw(key, step, low[c], high[c]) < link_success:
                out[c] = True
                break


def contacts_delivered(key, low, high, first_step, last_step, link_success: float):
    """Whether each contact's link succeeded in at least one of its steps.

    ``low``/``high`` (C,) robot ids, ``first_step``/``last_step`` (C,) the first and last
    step the pair was in range; ``key`` the run's link key. Uses the engine's own
    :func:`link_draw`, so it says what the run did (the link-loss analysis's measurement).
    """
    out = np.empty(len(low), dtype=np.bool_)
    _contacts_delivered(
        np.uint64(key),
        np.asarray(low, np.int64),
        np.asarray(high, np.int64),
        np.asarray(first_step, np.int64),
        np.asarray(last_step, np.int64),
        float(link_success),
        out,
    )
    return out


@njit(cache=True, error_model="numpy")
def sense(
    pos, sense_radius, targets_pos, targets_vel, step, value, stamp, hops, noise, obs_noise, side,
    sight, occupied, resolution, failing, fail_step,
):  # fmt: skip
    """Robots within their sensing radius of a target observe it now (stamp = ``step``).

    ``sense_radius`` (N,) [m]; ``targets_pos``/``targets_vel`` (K, steps + 1, 2);
    ``noise`` (N, K, 2) holds standard normals, used when ``obs_noise > 0`` [m]; a noisy
    fix is clipped to the arena. When ``failing``, a robot whose ``fail_step`` (N,) is
    ``step`` or earlier has failed and senses nothing.

    The arrays come one by one, not in their containers, because the paper's lean kernel
    calls this every step: a container argument costs numba about 200 ns a call in
    reference counting, 5% of a step of a 40-robot team.
    """
    for t in range(targets_pos.shape[0]):
        target_x = targets_pos[t, step, 0]
        target_y = targets_pos[t, step, 1]
        for i in range(pos.shape[0]):
            if failing and fail_step[i] <= step:
                continue
            r2 = sense_radius[i] * sense_radius[i]
            dx = pos[i, 0] - target_x
            dy = pos[i, 1] - target_y
            if dx * dx + dy * dy <= r2:
                if sight and not segment_clear(
                    occupied, resolution, pos[i, 0], pos[i, 1], target_x, target_y
                ):
                    continue  # a wall between robot and target: no fix
                ex, ey = target_x, target_y
                if obs_noise > 0.0:
                    ex = min(max(ex + obs_noise * noise[i, t, 0], 0.0), side)
                    ey = min(max(ey + obs_noise * noise[i, t, 1], 0.0), side)
                value[t, i, 0] = ex
                value[t, i, 1] = ey
                value[t, i, 2] = targets_vel[t, step, 0]
                value[t, i, 3] = targets_vel[t, step, 1]
                stamp[t, i] = step
                hops[t, i] = 0


@njit(cache=True, error_model="numpy")
def reset_sources(stamp, source, best):
    """Every robot starts out keeping its own estimates."""
    for t in range(stamp.shape[0]):
        for i in range(stamp.shape[1]):
            source[t, i] = i
            best[t, i] = stamp[t, i]


@njit(cache=True, error_model="numpy")
def choose_in_groups(group, stamp, robot_id, source, best_stamp, best_robot):
    """Each robot takes the freshest estimate of its group (flood: component; oracle: all).

    ``group`` (N,) gives a group label in ``0..N-1``; ``best_stamp``/``best_robot`` are
    (N,) work arrays. Ties keep the robot's own; else the lowest robot id with that stamp.
    """
    n = stamp.shape[1]
    for t in range(stamp.shape[0]):
        for g in range(n):
            best_stamp[g] = -2
            best_robot[g] = -1
        for i in range(n):
            g = group[i]
            s = stamp[t, i]
            if s > best_stamp[g] or (s == best_stamp[g] and robot_id[i] < robot_id[best_robot[g]]):
                best_stamp[g] = s
                best_robot[g] = i
        for i in range(n):
            g = group[i]
            source[t, i] = i if stamp[t, i] >= best_stamp[g] else best_robot[g]


@njit(cache=True, error_model="numpy")
def limit_bandwidth(source, stamp, bandwidth, gains):
    """Keep at most ``bandwidth`` received estimates per robot: the largest gains in stamp
    (``stamp[source] - stamp[own]``, a robot without an estimate counting -1), ties to the
    lower target index; the others revert to the robot's own. ``gains`` is (K,) work."""
    k, n = source.shape
    for i in range(n):
        offered = 0
        for t in range(k):
            if source[t, i] != i:
                offered += 1
        if offered <= bandwidth:
            continue
        for t in range(k):
            j = source[t, i]
            gains[t] = stamp[t, j] - stamp[t, i] if j != i else -1
        for _ in range(bandwidth):
            pick = 0
            for t in range(1, k):
                if gains[t] > gains[pick]:
                    pick = t
            gains[pick] = -2  # taken
        for t in range(k):
            if gains[t] != -2:
                source[t, i] = i


@njit(cache=True, error_model="numpy")
def adopt(source, value, stamp, hops, gathered, gathered_stamp, changed):
    """Apply all choices at once: robot ``i`` copies slot ``source[t, i]``'s estimate of
    target ``t``, one hop further from its sensing.

    Gathers first, then scatters, so that nobody relays what it received this step.
    ``gathered`` (N K, 4), ``gathered_stamp`` (N K, 2: stamp, hops) and ``changed`` (N K,
    2: robot, target) are work arrays. Returns the number of estimates that changed.
    """
    count = 0
    for t in range(source.shape[0]):
        for i in range(source.shape[1]):
            j = source[t, i]
            if j != i:
                changed[count, 0] = i
                changed[count, 1] = t
                gathered_stamp[count, 0] = stamp[t, j]
                gathered_stamp[count, 1] = hops[t, j] + 1
                for c in range(4):
                    gathered[count, c] = value[t, j, c]
                count += 1
    for u in range(count):
        i = changed[u, 0]
        t = changed[u, 1]
        stamp[t, i] = gathered_stamp[u, 0]
        hops[t, i] = gathered_stamp[u, 1]
        for c in range(4):
            value[t, i, c] = gathered[u, c]
    return count
