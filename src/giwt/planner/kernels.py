"""Numba kernels of the DHbug planner: one tick of modes A-F for N robots at once.

See docs/design.md#planner-and-rollouts.

:func:`plan_step` is the whole tick; the rest are its steps (teammate discs, waiting, the
goal fix, the safe-direction searches of B and of following, the loop test). They read the
named tuples of :mod:`giwt.planner.dhbug` (:class:`~giwt.planner.dhbug.PlanInputs`,
:class:`~giwt.planner.dhbug.TeamArrays`, :class:`~giwt.planner.dhbug.PlannerState`,
:class:`~giwt.planner.dhbug.PlannerParams`, :class:`~giwt.planner.dhbug.PlanOutputs`) and
write the state and outputs in place. The behaviour is described in
:mod:`giwt.planner.dhbug`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from giwt.planner.safe_zone import (
    HALF_PI,
    close_points,
    safe_toward,
    speed_toward,
    wrap_angle,
)

# Planner modes; MODE_LETTERS[mode] is the letter in traces (W = waiting, I = inactive).
STANDBY, MODE_A, MODE_B, MODE_C, MODE_D, MODE_E, MODE_F, REACHED, UNREACHABLE = range(9)
MODE_LETTERS = "SABCDEFGU"
WAIT_LETTER, INACTIVE_LETTER = "W", "I"
#: Turn sides: +1 = left (C then E), -1 = right (D then F).
LEFT, RIGHT = 1, -1


@njit(cache=True)
def clip(x, lo, hi):  # pragma: no cover - compiled
    """X clipped to [lo, hi]."""
    return min(max(x, lo), hi)


@njit(cache=True)
def insert_disc(out, a0, inc, cx, cy, r, body):  # pragma: no cover - compiled
    """Lower the ranges of ``out`` (beam k at a0 + k inc) to a disc at (cx, cy), radius r.

    A disc that holds the robot blocks the half-plane toward its centre at the body
    clearance, so that the robot moves away rather than freezing.
    """
    beams = out.shape[0]
    c = math.hypot(cx, cy)
    beta = math.atan2(cy, cx)
    if c <= r:
        gap = max(c - body, 0.0)
        for k in range(beams):
            if abs(wrap_angle(a0 + k * inc - beta)) < HALF_PI and gap < out[k]:
                out[k] = gap
        return
    half = math.asin(r / c)
    k0 = int(math.floor((beta - half - a0) / inc))
    k1 = int(math.ceil((beta + half - a0) / inc))
    for kk in range(k0, k1 + 1):
        k = kk % beams
        a = a0 + k * inc
        uc = cx * math.cos(a) + cy * math.sin(a)
        disc = uc * uc - (c * c - r * r)
        if uc > 0.0 and disc >= 0.0:
            t = uc - math.sqrt(disc)
            if t < out[k]:
                out[k] = t


@njit(cache=True)
def merge_teammates(i, raw, a0, inc, out, team, prio_i, p):  # pragma: no cover - compiled
    """Copy the raw scan into ``out`` and draw the teammates treated as obstacles.

    Every detected teammate is a disc except a moving higher-priority one (that one is
    handled by waiting). A teammate still rolling (moving with lower priority, or braking
    after it reached its goal) is inflated by its stopping distance v^2 / (2 a_max) + v dt,
    so it can brake inside its disc.
    Returns the nearest merged range [m].
    """
    nearest = np.inf
    for k in range(raw.shape[0]):
        out[k] = raw[k]
    for j in range(team.valid.shape[1]):
        if not team.valid[i, j]:
            continue
        if (not team.static[i, j]) and team.prio[i, j] < prio_i:
            continue
        # any teammate still rolling (a moving lower-priority one, or one that has just
        # reached its goal and brakes) is inflated by its stopping distance
        vj = math.hypot(team.vx[i, j], team.vy[i, j])
        r = p.radius + vj * vj / (2.0 * p.a_max) + vj * p.dt
        if math.hypot(team.x[i, j], team.y[i, j]) - r > p.disc_horizon:
            continue
        insert_disc(out, a0, inc, team.x[i, j], team.y[i, j], r, p.radius)
    for k in range(out.shape[0]):
        if out[k] < nearest:
            nearest = out[k]
    return nearest


@njit(cache=True)
def must_wait(i, waiting, own_v, team, prio_i, safety_dist):  # pragma: no cover - compiled
    """Collision avoidance (docs/design.md#planner-and-rollouts): does robot i wait this step?

    Start waiting when a moving higher-priority teammate within the safety distance is
    approaching (range rate < 0); keep waiting until none is within the safety distance.
    """
    near = False
    approaching = False
    for j in range(team.valid.shape[1]):
        if not team.valid[i, j] or team.static[i, j] or team.prio[i, j] >= prio_i:
            continue
        c = math.hypot(team.x[i, j], team.y[i, j])
        if c < safety_dist:
            near = True
            rate = (team.x[i, j] * (team.vx[i, j] - own_v) + team.y[i, j] * team.vy[i, j]) / max(
                c, 1e-9
            )  # [m/s] range rate
            if rate < 0.0:
                approaching = True
    if waiting:
        return near
    return approaching


@njit(cache=True)
def update_goal_fix(i, x, y, psi, dist, g_a, g_b, goal_fix, goal_xy, tol):  # pragma: no cover
    """Goal position in the odom frame from what the robot sees.

    In view (``dist`` not NaN) the goal is p + dist (cos psi, sin psi), exact. Otherwise
    every bearing line {p + s u(psi)} adds n n^T (n its normal) to a 2 x 2 least-squares
    system whose solution is the lines' intersection; it is used once the lines are far
    from parallel (det > tol trace^2).
    """
    if not math.isnan(dist):
        goal_xy[i, 0] = x + dist * math.cos(psi)
        goal_xy[i, 1] = y + dist * math.sin(psi)
        goal_fix[i] = 2
        return
    if goal_fix[i] == 2:
        return
    nx = -math.sin(psi)
    ny = math.cos(psi)
    g_a[i, 0] += nx * nx
    g_a[i, 1] += nx * ny
    g_a[i, 2] += ny * ny
    c = nx * x + ny * y
    g_b[i, 0] += nx * c
    g_b[i, 1] += ny * c
    det = g_a[i, 0] * g_a[i, 2] - g_a[i, 1] * g_a[i, 1]
    tr = g_a[i, 0] + g_a[i, 2]
    if det > tol * tr * tr:
        goal_xy[i, 0] = (g_a[i, 2] * g_b[i, 0] - g_a[i, 1] * g_b[i, 1]) / det
        goal_xy[i, 1] = (g_a[i, 0] * g_b[i, 1] - g_a[i, 1] * g_b[i, 0]) / det
        goal_fix[i] = 1


@njit(cache=True)
def speed_along(phi, pts, n, p):  # pragma: no cover - compiled
    """Safe speed [m/s] along ``phi`` [rad] (eq. 2) over the close points ``pts``."""
    return speed_toward(
        math.cos(phi),
        math.sin(phi),
        pts[0],
        pts[1],
        pts[2],
        n,
        p.r_safe,
        p.cos_half,
        p.oa,
        p.a_max,
        p.v_max,
    )


@njit(cache=True)
def is_safe(phi, pts, n, p):  # pragma: no cover - compiled
    """Is ``phi`` [rad] a safe direction: safe speed (eq. 2) >= planner.v_safe_min?"""
    return safe_toward(
        math.cos(phi),
        math.sin(phi),
        pts[0],
        pts[1],
        pts[2],
        n,
        p.r_safe,
        p.cos_half,
        p.oa,
        p.a_max,
        p.v_safe_min,
    )


@njit(cache=True)
def find_goal_direction(theta_goal, pts, n, inc, p):  # pragma: no cover - compiled
    """Mode B: the safe direction closest to the goal within pi/2 - theta_1 of it, or NaN.

    Candidates are theta_goal, then theta_goal +- s inc for s = 1, 2, ...; of a pair the
    one on the goal's side of the heading is tried first.
    """
    if is_safe(theta_goal, pts, n, p):
        return theta_goal
    window = HALF_PI - p.theta_1
    first = 1.0 if theta_goal >= 0.0 else -1.0
    s = 1
    while s * inc < window:
        for sign in (first, -first):
            phi = theta_goal + sign * s * inc
            if is_safe(phi, pts, n, p):
                return phi
        s += 1
    return np.nan


@njit(cache=True)
def obstacle_bearing(ranges, angles, side, lookahead):  # pragma: no cover - compiled
    """Where the following search starts, and the range [m] of the followed obstacle.

    The followed side is the right for side +1 (beams in [-pi, 0]) and the left for -1
    (``angles`` wrapped to [-pi, pi)). The search starts at the nearest return in the
    rear quadrant of that side when it lies within ``lookahead``, so that a robot passing
    a gap sweeps from the gap's near edge into it; otherwise at the nearest return of the
    whole side.

    Returns:
        (start bearing [rad], nearest range on the followed side [m]).
    """
    best_rear, beta_rear = np.inf, -side * HALF_PI
    best_side, beta_side = np.inf, -side * HALF_PI
    for k in range(ranges.shape[0]):
        a = angles[k]
        if side * a <= 0.0 or a <= -math.pi + 1e-9:
            if ranges[k] < best_side:
                best_side, beta_side = ranges[k], a
            if abs(a) >= HALF_PI and ranges[k] < best_rear:
                best_rear, beta_rear = ranges[k], a
    if best_rear < lookahead:
        return beta_rear, best_side
    return beta_side, best_side


@njit(cache=True)
def corridor_free(c_phi, s_phi, pts, n, half_width, length):  # pragma: no cover - compiled
    """True when no return lies in the corridor of ``half_width`` [m] along the direction
    (c_phi, s_phi), from the robot up to ``length`` [m] ahead.
    """
    pc, ps, pd = pts[0], pts[1], pts[2]
    for j in range(n):
        along = pd[j] * (pc[j] * c_phi + ps[j] * s_phi)
        if 0.0 < along < length and pd[j] * abs(ps[j] * c_phi - pc[j] * s_phi) < half_width:
            return False
    return True


@njit(cache=True)
def find_follow_direction(start, side, pts, n, inc, p):  # pragma: no cover - compiled
    """Modes C-F: the edge of the free space next to the followed obstacle, or NaN.

    From ``start`` (a bearing into the obstacle) the search turns away from it
    (counter-clockwise for side +1, obstacle on the right; clockwise for -1) to the first
    direction whose corridor of half-width ``planner.follow_dist`` is free for
    ``planner.follow_lookahead`` and which is safe (eq. 2). Beside a straight wall at
    range h this steers by about (h - follow_dist) / follow_lookahead toward it, a
    proportional distance keeper; round a corner it circles at follow_dist; passing an
    opening wider than 2 follow_dist it turns into it, as a Bug boundary follower must.
    In a passage narrower than the corridor the first safe direction is taken instead.
    """
    steps = int(2.0 * math.pi / inc)
    for s in range(steps):
        phi = wrap_angle(start + side * s * inc)
        c, sn = math.cos(phi), math.sin(phi)
        if corridor_free(c, sn, pts, n, p.follow_dist, p.follow_lookahead) and safe_toward(
            c, sn, pts[0], pts[1], pts[2], n, p.r_safe, p.cos_half, p.oa, p.a_max, p.v_safe_min
        ):
            return phi
    for s in range(steps):  # a passage narrower than the corridor: safe is enough
        phi = wrap_angle(start + side * s * inc)
        if is_safe(phi, pts, n, p):
            return phi
    return np.nan


@njit(cache=True)
def command_along(phi, in_b, i, spin, pts, n, p):  # pragma: no cover - compiled
    """(v, w) that steer toward direction ``phi`` [rad] with w = k phi.

    The speed is the safe speed ahead (eq. 2 along the heading), in B also that of ``phi``
    (the paper's "corresponding velocity"), scaled down by cos(phi) while the heading is
    off. While the heading itself is not safe the robot turns in place toward ``phi`` at
    ``planner.w_turn`` (a plain w = k phi would creep up to the edge of the safe zone),
    keeping the sense of turn (``spin[i]``) until the heading is safe again, so that two
    free sides of equal angle cannot make it dither.
    """
    v_ahead = speed_toward(
        1.0, 0.0, pts[0], pts[1], pts[2], n, p.r_safe, p.cos_half, p.oa, p.a_max, p.v_max
    )
    if v_ahead < p.v_safe_min:
        if spin[i] == 0:
            spin[i] = 1 if phi >= 0.0 else -1
        rate = p.w_turn
        if spin[i] * phi > 0.0:
            rate = min(rate, abs(phi) / p.dt)  # land on phi, do not jump a narrow sector
        return 0.0, clip(spin[i] * rate, -p.w_max, p.w_max)
    spin[i] = 0
    v = min(v_ahead, p.v_max * max(math.cos(phi), 0.0))
    if in_b:
        v = min(v, speed_along(phi, pts, n, p))
    return v, clip(p.k * phi, -p.w_max, p.w_max)


@njit(cache=True)
def closes_loop(i, x, y, side, st, p):  # pragma: no cover - compiled
    """Mark the follow path every loop_anchor_step and tell whether it has closed a loop.

    A loop is closed when the robot is back within loop_radius of an earlier mark, at
    least loop_min_length of path and loop_winding of heading change *round the
    obstacle* after it (clockwise for side +1, obstacle on the right): it has gone all
    the way round some boundary (not necessarily the one met at the hit point, as a
    follower can slip from one obstacle to the next). Turning the other way (round the
    inside of a pocket or an enclosure) is not a loop round an obstacle.
    """
    k_max = st.anchors.shape[1]
    if st.follow_len[i] >= st.n_anchors[i] * p.loop_anchor_step:
        j = st.n_anchors[i] % k_max
        st.anchors[i, j, 0], st.anchors[i, j, 1] = x, y
        st.anchors[i, j, 2], st.anchors[i, j, 3] = st.winding[i], st.follow_len[i]
        st.n_anchors[i] += 1
    for j in range(min(st.n_anchors[i], k_max)):
        if (
            st.follow_len[i] - st.anchors[i, j, 3] >= p.loop_min_length
            and math.hypot(x - st.anchors[i, j, 0], y - st.anchors[i, j, 1]) < p.loop_radius
            and -side * (st.winding[i] - st.anchors[i, j, 2]) >= p.loop_winding
        ):
            return True
    return False


@njit(cache=True)
def broadcast_codes(
    mode, waiting, v_cmd, speeds, use_speeds, active, use_active, code
):  # pragma: no cover - compiled
    """Fill code (N,) with the broadcast states of ``DHBugPlanner.broadcast_states``:
    1 waiting (or told to stand, v_cmd <= 0, and stopped, |speed| < 1e-6, when
    ``use_speeds``), 2 finished or (when ``use_active``) inactive, else 0.
    """
    for i in range(mode.shape[0]):
        c = 1 if waiting[i] else 0
        if use_speeds and v_cmd[i] <= 0.0 and abs(speeds[i]) < 1e-6:
            c = 1
        if mode[i] == REACHED or mode[i] == UNREACHABLE or (use_active and not active[i]):
            c = 2
        code[i] = c


@njit(cache=True)
def plan_step(inp, team, st, p, out):  # pragma: no cover - compiled
    """One planner tick for every robot (modes A-F, leave and loop tests, waiting).

    Args:
        inp: the scans, goal observations and odometry of this tick (``PlanInputs``).
        team: the detected teammates (``TeamArrays``).
        st: the per-robot state (``PlannerState``), updated in place.
        p: the parameters (``PlannerParams``).
        out: the commands (``PlanOutputs``), written in place: v [m/s], w [rad/s] and
            ``key``, set for the robots whose B step finds no safe direction (their hit
            point is recorded; the caller asks the turn policy and moves them to C or D).
    """
    ranges, a0, inc, angles = inp.ranges, inp.angle_min, inp.angle_increment, inp.angles
    goal_bearing, goal_dist, odom, speed = inp.goal_bearing, inp.goal_distance, inp.odom, inp.speed
    active, prio = inp.active, inp.priorities
    out_v, out_w, out_key = out.v, out.w, out.key
    n, beams = ranges.shape
    merged = np.empty(beams)
    pts = np.empty((3, beams))  # close points of the merged scan: cos, sin, range
    cos_a = np.cos(angles)
    sin_a = np.sin(angles)
    for i in range(n):
        out_v[i] = 0.0
        out_w[i] = 0.0
        out_key[i] = False
        m = st.mode[i]
        if (not active[i]) or m == REACHED or m == UNREACHABLE:
            continue
        x, y, yaw = odom[i, 0], odom[i, 1], odom[i, 2]
        # odometry bookkeeping of the current follow
        if st.has_last[i] and (m == MODE_E or m == MODE_F):
            st.follow_len[i] += math.hypot(x - st.last[i, 0], y - st.last[i, 1])
            st.winding[i] += wrap_angle(yaw - st.last[i, 2])
        st.last[i, 0], st.last[i, 1], st.last[i, 2] = x, y, yaw
        st.has_last[i] = True
        tg = goal_bearing[i]
        update_goal_fix(
            i, x, y, yaw + tg, goal_dist[i], st.g_a, st.g_b, st.goal_fix, st.goal_xy, p.goal_fix_tol
        )
        if (not math.isnan(goal_dist[i])) and goal_dist[i] < p.r_goal:
            st.mode[i] = REACHED
            continue
        st.nearest[i] = merge_teammates(i, ranges[i], a0, inc, merged, team, prio[i], p)
        st.waiting[i] = must_wait(i, st.waiting[i], speed[i], team, prio[i], p.safety_dist)
        if st.waiting[i]:
            continue  # collision avoidance: v = w = 0, the mode is kept
        n_pts = close_points(merged, cos_a, sin_a, p.reach_all, pts[0], pts[1], pts[2])
        if m == STANDBY:
            m = MODE_A
        if m == MODE_A:
            st.spin[i] = 0
            if abs(tg) < p.theta_0:
                m = MODE_B
            else:
                out_w[i] = clip(p.k * tg, -p.w_max, p.w_max)
        if m == MODE_B:
            if abs(tg) >= HALF_PI:
                m = MODE_A
                out_w[i] = clip(p.k * tg, -p.w_max, p.w_max)
            else:
                phi = find_goal_direction(tg, pts, n_pts, inc, p)
                if math.isnan(phi):  # key point: no safe |theta| < pi/2 - theta_1
                    out_key[i] = True
                    st.hit[i, 0], st.hit[i, 1] = x, y
                else:
                    out_v[i], out_w[i] = command_along(phi, True, i, st.spin, pts, n_pts, p)
        if m == MODE_C or m == MODE_D:
            side = st.side[i]
            start, _ = obstacle_bearing(merged, angles, side, p.follow_lookahead)
            phi = find_follow_direction(start, side, pts, n_pts, inc, p)
            if (not math.isnan(phi)) and abs(phi) < HALF_PI - p.theta_1:
                m = MODE_E if side > 0 else MODE_F
                st.spin[i] = 0
                st.winding[i] = 0.0
                st.follow_len[i] = 0.0
                st.n_anchors[i] = 0
                st.free_leave[i] = False
            elif not math.isnan(phi):
                out_w[i] = clip(side * p.w_turn, -p.w_max, p.w_max)
            # else: hold still; no direction is safe whatever the heading
        if m == MODE_E or m == MODE_F:
            side = st.side[i]
            start, near_side = obstacle_bearing(merged, angles, side, p.follow_lookahead)
            to_hit = math.hypot(x - st.hit[i, 0], y - st.hit[i, 1])
            leave = False
            if not p.leave_distance:  # the paper's rule alone: goal on the free side
                leave = side * tg > 0.0 and is_safe(tg, pts, n_pts, p)
            elif (st.goal_fix[i] > 0 or st.free_leave[i]) and side * tg > 0.0:
                closer = st.free_leave[i]
                if st.goal_fix[i] > 0:
                    d_now = math.hypot(st.goal_xy[i, 0] - x, st.goal_xy[i, 1] - y)
                    d_hit = math.hypot(
                        st.goal_xy[i, 0] - st.hit[i, 0], st.goal_xy[i, 1] - st.hit[i, 1]
                    )
                    closer = closer or d_now < d_hit - p.leave_margin
                leave = closer and is_safe(tg, pts, n_pts, p)  # the leave rule
            looped = closes_loop(i, x, y, side, st, p)
            if (
                to_hit < p.loop_radius
                and -side * st.winding[i] >= p.loop_winding
                and st.follow_len[i] >= p.loop_min_length
            ):
                m = UNREACHABLE  # all the way round the obstacle met at the hit point
            elif looped and st.free_leave[i]:
                m = UNREACHABLE  # round another boundary twice without a way out
            elif looped:
                st.free_leave[i] = True
                st.n_anchors[i] = 0
            if m == UNREACHABLE:
                pass
            elif leave or near_side > p.follow_lost_dist:
                m = MODE_A
                out_w[i] = clip(p.k * tg, -p.w_max, p.w_max)
            else:
                phi = find_follow_direction(start, side, pts, n_pts, inc, p)
                if not math.isnan(phi):  # else hold: boxed in (by teammates, mostly)
                    out_v[i], out_w[i] = command_along(phi, False, i, st.spin, pts, n_pts, p)
        st.mode[i] = m
        out_v[i] = clip(out_v[i], 0.0, p.v_max)
