"""Motion models (docs/model.md sections 1 and 2): reflection, CRW, lawnmower, target paths.

Pure numba kernels over arrays and scalars. Positions in metres, headings in radians,
speeds in m/s, time step ``dt`` in seconds.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from kinetrack.codes import RobotMotionCode, TargetMotionCode
from kinetrack.models.routes import follow_guide
from kinetrack.models.sight import _cell, bounce, segment_clear, surely_clear

TARGET_CRW, TARGET_BILLIARD, TARGET_WAYPOINT = (int(member) for member in TargetMotionCode)
ROBOT_CRW, ROBOT_LAWNMOWER, ROBOT_RENDEZVOUS = (int(member) for member in RobotMotionCode)


@njit(cache=True, error_model="numpy", inline="always")
def reflect_heading(x, y, heading, side):
    """Mirror a point back into ``[0, side]^2``; flip the heading's normal component.

    Returns ``(x, y, heading)``. Crossing a vertical wall maps heading ``h -> pi - h``
    (``v_x`` flips), a horizontal wall ``h -> -h`` (``v_y`` flips).
    """
    if x < 0.0:
        x = -x
        heading = math.pi - heading
    elif x > side:
        x = 2.0 * side - x
        heading = math.pi - heading
    if y < 0.0:
        y = -y
        heading = -heading
    elif y > side:
        y = 2.0 * side - y
        heading = -heading
    return x, y, heading


@njit(cache=True, error_model="numpy", inline="always")
def crw_move(x, y, heading, turn_draw, speed, kick, dt, side):
    """One CRW step of one robot: turn by ``kick * turn_draw``, move ``speed * dt``,
    reflect. Returns ``(x, y, heading)``."""
    h = heading + kick * turn_draw
    step = speed * dt
    x = x + step * math.cos(h)
    y = y + step * math.sin(h)
    return reflect_heading(x, y, h, side)


@njit(cache=True, error_model="numpy")
def crw_step(pos, heading, turn_noise_row, speed, turn_noise, dt, side):
    """Advance correlated random walkers one step in place.

    Parameters
    ----------
    pos : (N, 2) float64, metres; heading : (N,) float64, radians
    turn_noise_row : (N,) float64, standard normal draws for this step
    speed : (N,) float64, each robot's speed [m/s]
    """
    kick = turn_noise * math.sqrt(dt)
    for i in range(pos.shape[0]):
        x, y, h = crw_move(
            pos[i, 0], pos[i, 1], heading[i], turn_noise_row[i], speed[i], kick, dt, side
        )
        pos[i, 0] = x
        pos[i, 1] = y
        heading[i] = h


@njit(cache=True, error_model="numpy")
def next_visible(waypoints, first, x, y, occupied, resolution):
    """Index of the first candidate waypoint from ``first`` on that is in clear sight of
    ``(x, y)`` on the map (so that the straight way there crosses no wall and stays in the
    mover's region), or -1 when none is."""
    for index in range(first, waypoints.shape[0]):
        if segment_clear(occupied, resolution, x, y, waypoints[index, 0], waypoints[index, 1]):
            return index
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def crw_move_map(
    x, y, heading, turn_draw, speed, kick, dt, side, occupied, clearance, resolution
):  # fmt: skip
    """:func:`crw_move` on a map: the step is traced from the robot's cell and reflects
    off occupied cells (:func:`~kinetrack.models.sight.bounce`); a step shorter than its
    start cell's ``clearance`` cannot meet one and is not traced. Returns
    ``(x, y, heading)``."""
    x1, y1, h = crw_move(x, y, heading, turn_draw, speed, kick, dt, side)
    if surely_clear(clearance, resolution, x, y, x1, y1):
        return x1, y1, h
    return bounce(occupied, resolution, side, x, y, x1, y1, h)


@njit(cache=True, error_model="numpy")
def crw_step_map(
    pos, heading, turn_noise_row, speed, turn_noise, dt, side, occupied, clearance, resolution
):
    """:func:`crw_step` on a map, robot by robot with :func:`crw_move_map`."""
    kick = turn_noise * math.sqrt(dt)
    for i in range(pos.shape[0]):
        x, y, h = crw_move_map(
            pos[i, 0], pos[i, 1], heading[i], turn_noise_row[i], speed[i], kick, dt, side,
            occupied, clearance, resolution,
        )  # fmt: skip
        pos[i, 0] = x
        pos[i, 1] = y
        heading[i] = h


@njit(cache=True, error_model="numpy", inline="always")
def rendezvous_move(x, y, heading, turn_draw, speed, kick, dt, side, fresh, reach, meet_x, meet_y):
    """One step of a rendezvous robot (docs/model.md, "Rendezvous").

    A robot holding a fresh estimate (``fresh``) that is farther than ``reach`` (r_c / 2)
    from the meeting point heads straight for it, by ``min(speed * dt, distance)`` so that
    it never overshoots (the arena is convex, so it stays inside); otherwise it takes a CRW
    step. Returns ``(x, y, heading)``.
    """
    if fresh:
        dx = meet_x - x
        dy = meet_y - y
        distance = math.sqrt(dx * dx + dy * dy)
        if distance > reach:
            h = math.atan2(dy, dx)
            travel = min(speed * dt, distance)
            x = min(max(x + travel * math.cos(h), 0.0), side)
            y = min(max(y + travel * math.sin(h), 0.0), side)
            return x, y, h
    return crw_move(x, y, heading, turn_draw, speed, kick, dt, side)


@njit(cache=True, error_model="numpy")
def rendezvous_move_map(
    x, y, heading, turn_draw, speed, kick, dt, side, fresh, reach, meet_x, meet_y, occupied,
    clearance, resolution, guide,
):  # fmt: skip
    """:func:`rendezvous_move` on a map (docs/model.md section 16): a fresh robot farther
    than ``reach`` from the meeting point follows the shortest route there
    (:func:`~kinetrack.models.routes.follow_guide` over ``guide``, the next cell towards
    it) by ``speed * dt``; a robot in a region the point is not in, or not fresh, or
    already near, takes a CRW step that reflects off obstacles."""
    rows, cols = occupied.shape
    if fresh and guide[_cell(y, resolution, rows) * cols + _cell(x, resolution, cols)] >= 0:
        dx = meet_x - x
        dy = meet_y - y
        if dx * dx + dy * dy > reach * reach:
            x, y, h = follow_guide(guide, resolution, cols, x, y, speed * dt, meet_x, meet_y)
            return x, y, (heading if math.isnan(h) else h)
    return crw_move_map(
        x, y, heading, turn_draw, speed, kick, dt, side, occupied, clearance, resolution
    )


@intrinsic
def _fused_multiply_add(typingctx, a, b, c):
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma``: one instruction where the
    processor has it, else the C library's ``fma``, which is exact too)."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        double = ir.DoubleType()
        fma = builder.module.declare_intrinsic(
            "llvm.fma", [double], ir.FunctionType(double, [double, double, double])
        )
        return builder.call(fma, args)

    return signature, codegen


@njit(cache=True, error_model="numpy", inline="always")
def floor_divmod(a, b):
    """``(a // b, a % b)`` of Python's floats, bit for bit, for ``0 < a < 2**40 b`` and
    ``b > 0`` (outside that, zeros of either sign included, Python's own operators).

    The quotient ``q`` is the rounded ``a / b`` truncated. Rounding is monotonic and the
    true floor ``f`` is a double (under 2**40), so ``q`` is ``f`` or, where ``a / b``
    rounded up to the next integer, ``f + 1``: then the remainder ``a - q b`` is negative,
    and ``q`` steps back by one. The remainder is computed with one rounding (a fused
    multiply-add), so it is exact: ``a - f b`` is the exact ``fmod``, which a double
    always holds. Compiled ``%`` and ``//``
    call the C library's ``fmod``, a tenth of a lawnmower run's time (two calls per robot
    and step), and an exact long division took half of that.
    """
    if not (a > 0.0 and b > 0.0 and a < b * 1099511627776.0):  # NaN fails too
        return a // b, a % b
    if a < b:
        return 0.0, a
    quotient = float(int(a / b))
    remainder = _fused_multiply_add(-quotient, b, a)
    if remainder < 0.0:
        quotient -= 1.0
        remainder = _fused_multiply_add(-quotient, b, a)
    return quotient, remainder


@njit(cache=True, error_model="numpy", inline="always")
def lawnmower_point(arc, axis, offset, forward, n_lanes, side, spacing):
    """Position at arc length ``arc`` along a robot's closed boustrophedon cycle.

    The forward polyline runs lane 0 (perpendicular coordinate ``offset``) wall to wall,
    steps ``spacing`` along the wall to the next lane, runs it the other way, and so on
    for ``n_lanes`` lanes; the cycle then retraces it back, so its length is ``2 P`` with
    ``P = n_lanes * side + (n_lanes - 1) * spacing``. ``forward`` is +1 when lane 0 runs
    towards increasing coordinate. ``axis`` 0: lanes parallel to x; 1: parallel to y.
    """
    polyline = n_lanes * side + (n_lanes - 1) * spacing
    s = floor_divmod(arc, 2.0 * polyline)[1]
    if s > polyline:
        s = 2.0 * polyline - s
    period = side + spacing
    lane = min(int(floor_divmod(s, period)[0]), n_lanes - 1)
    rest = s - lane * period
    up = forward if lane % 2 == 0 else -forward
    if rest <= side:
        along = rest if up > 0 else side - rest
        across = offset + lane * spacing
    else:
        along = side if up > 0 else 0.0
        across = offset + lane * spacing + (rest - side)
    # rounding can put the last lane's end a hair past the wall
    across = min(max(across, 0.0), side)
    along = min(max(along, 0.0), side)
    if axis == 0:
        return along, across
    return across, along


@njit(cache=True, error_model="numpy")
def lawnmower_positions(pos, t, axis, offset, forward, n_lanes, phase, speed, side, sense_radius):
    """Set ``pos`` (N, 2) to every lawnmower robot's position at time ``t`` [s].

    ``speed`` and ``sense_radius`` are (N,) [m/s, m]; lanes are ``2 r_s`` apart.
    """
    for i in range(pos.shape[0]):
        x, y = lawnmower_point(
            phase[i] + speed[i] * t,
            axis[i],
            offset[i],
            forward[i],
            n_lanes[i],
            side,
            2.0 * sense_radius[i],
        )
        pos[i, 0] = x
        pos[i, 1] = y


@njit(cache=True, error_model="numpy")
def replay_positions(pos, replay_pos, row, robot_id):
    """Set ``pos`` (N, 2) to logged positions ``replay_pos[row, robot_id]`` (replay; the
    block's rows, by robot id)."""
    for i in range(pos.shape[0]):
        pos[i, 0] = replay_pos[row, robot_id[i], 0]
        pos[i, 1] = replay_pos[row, robot_id[i], 1]


def lawnmower_cycle_length(
    n_lanes: np.ndarray, side: float, spacing: float | np.ndarray
) -> np.ndarray:
    """Length ``2 P`` of each robot's closed lawnmower cycle [m]."""
    return 2.0 * (n_lanes * side + (n_lanes - 1) * spacing)


@njit(cache=True, error_model="numpy")
def target_path(
    kind, start, heading0, turn_noise_draws, waypoints, speed, turn_noise, dt, side,
    occupied, resolution,
):  # fmt: skip
    """The target's positions and velocities at every step ``k = 0 .. steps``.

    Parameters
    ----------
    kind : int, 0 crw, 1 billiard (straight line, reflecting), 2 random waypoint
    start : (2,) initial position [m]; heading0 : initial heading [rad]
    turn_noise_draws : (steps,) standard normals (crw only)
    waypoints : (steps + 1, 2) candidate waypoints [m] (waypoint only; else (0, 2))
    occupied, resolution : the map's grid, (0, 0) without one: crw and billiard targets
        then reflect off obstacles as robots do, and a waypoint target skips candidates
        it cannot see (waiting where it is if none is left)

    Returns
    -------
    pos, vel : (steps + 1, 2) float64, metres and m/s
    """
    steps = turn_noise_draws.shape[0]
    pos = np.empty((steps + 1, 2))
    vel = np.empty((steps + 1, 2))
    x, y, h = start[0], start[1], heading0
    pos[0, 0], pos[0, 1] = x, y
    on_map = occupied.shape[0] > 0
    goal = 0
    if kind == TARGET_WAYPOINT:
        if on_map:
            goal = next_visible(waypoints, 0, x, y, occupied, resolution)
        if goal >= 0:
            h = math.atan2(waypoints[goal, 1] - y, waypoints[goal, 0] - x)
    vel[0, 0], vel[0, 1] = speed * math.cos(h), speed * math.sin(h)
    kick = turn_noise * math.sqrt(dt)
    step = speed * dt
    for k in range(1, steps + 1):
        moving = True
        if kind == TARGET_WAYPOINT:
            if goal < 0:  # no candidate left in sight: the target waits
                moving = False
            else:
                gx, gy = waypoints[goal, 0], waypoints[goal, 1]
                dist = math.hypot(gx - x, gy - y)
                if dist <= step:
                    x, y = gx, gy
                    goal += 1
                    if on_map:
                        goal = next_visible(waypoints, goal, x, y, occupied, resolution)
                    if goal >= 0:
                        h = math.atan2(waypoints[goal, 1] - y, waypoints[goal, 0] - x)
                else:
                    h = math.atan2(gy - y, gx - x)
                    x += step * math.cos(h)
                    y += step * math.sin(h)
        else:
            if kind == TARGET_CRW:
                h += kick * turn_noise_draws[k - 1]
            x0, y0 = x, y
            x += step * math.cos(h)
            y += step * math.sin(h)
            x, y, h = reflect_heading(x, y, h, side)
            if on_map:
                x, y, h = bounce(occupied, resolution, side, x0, y0, x, y, h)
        pos[k, 0], pos[k, 1] = x, y
        if moving:
            vel[k, 0], vel[k, 1] = speed * math.cos(h), speed * math.sin(h)
        else:
            vel[k, 0], vel[k, 1] = 0.0, 0.0
    return pos, vel
