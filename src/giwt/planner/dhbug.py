"""DHbug: the fundamental planner of GIWT, as a ROS-shaped node (SPEC 6).

At ``planner.rate`` (10 Hz) the node reads a LaserScan, its odometry, the goal bearing (and
the goal distance while the goal is in view) and its teammates' messages, and writes a
Twist (v, w). Modes follow the paper's Fig. 2:

- A: turn in place toward the goal, w = k theta_goal, until |theta_goal| < theta_0.
- B: move toward the goal along the safe direction theta closest to it, with the safe
  speed and w = k theta. A *key point* is reached when no direction with
  |theta - theta_goal| < pi/2 - theta_1 is safe; the turn policy then picks left (C) or
  right (D).
- C / D: turn in place (left / right) until a safe sector opens ahead.
- E / F: follow the obstacle, keeping it on the right (E, after a left turn) or on the
  left (F), until the robot has passed it; then back to A. The speed is the safe speed
  ahead ("determined by the safe zone in front of the robot").

A direction is *safe* when its safe speed (eq. 2, :mod:`giwt.planner.safe_zone`) is at
least ``planner.v_safe_min``. Choices the paper leaves open, each a config value:

- Following (``planner.follow_dist``, ``planner.follow_lookahead``): the robot steers to
  the edge of the free space next to the obstacle, the first direction, turning away
  from the obstacle, whose corridor of half-width follow_dist is free for the lookahead.
  This keeps about follow_dist off a wall, circles corners and turns into openings wider
  than 2 follow_dist (a Bug boundary follower); narrower passages take any safe
  direction.
- Leaving an obstacle (SPEC 6): the goal must be on the free side (goal and obstacle on
  opposite sides, the paper's rule), the direction to the goal must be safe, and the
  robot must be closer to the goal than the point where it met this obstacle by
  ``planner.leave_margin`` (DistBug / Bug2). Each leave point is closer to the goal than
  the last hit point and motion in B never moves away from the goal, so hit distances
  strictly decrease and a reachable goal is reached given time.
- Loops: back within ``planner.loop_radius`` of the hit point after turning
  ``planner.loop_winding`` round the obstacle (and driving ``planner.loop_min_length``)
  reports the goal *unreachable*. A loop closed round another boundary (the follower
  slipped onto a neighbouring obstacle) lifts the distance condition once; a second
  such loop reports unreachable.
- A robot with no safe direction at all (boxed in, mostly by teammates) holds still.

The robot has no global position (SPEC 2): the goal distance needed by the leave rule is
the odometry-frame goal fix, triangulated from the bearings seen along the path (exact
once the robot has moved off the line to the goal) or read directly while in view.

Collision avoidance (SPEC 6): priority by robot index (lower = higher priority). A robot
that sees a moving higher-priority teammate approach within ``planner.safety_dist`` waits
until every such teammate is beyond that distance; every other detected teammate
(lower-priority, waiting, standing or done) is drawn into the planner's own copy of the
scan as a disc, inflated by its stopping distance while it still moves. A robot that
stands (told v = 0 and stopped) broadcasts "waiting", so nobody waits for a robot that is
itself blocked.

Sources: Xu et al., "Distance histogram bug" (DH-bug); Lumelsky and Stepanov, Bug2;
Kamon and Rivlin, DistBug; the GIWT paper, Section III-B.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from giwt.planner.messages import (
    MOVING,
    STATIC,
    WAITING,
    GoalObservation,
    LaserScan,
    Odometry,
    TeammateMessage,
    Twist,
)
from giwt.planner.safe_zone import (
    HALF_PI,
    SafeZone,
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
#: Follow-path marks kept per robot for the loop test (planner.loop_anchor_step apart).
ANCHORS = 128


class PlannerParams(NamedTuple):
    """Scalar parameters of the kernel, read from cfg.planner and cfg.robot."""

    dt: float  # [s] 1 / planner.rate
    k: float  # angular gain [1/s]
    theta_0: float  # [rad] facing tolerance A -> B
    theta_1: float  # [rad] key-point margin
    r_goal: float  # [m]
    v_max: float  # [m/s]
    w_max: float  # [rad/s]
    a_max: float  # [m/s^2]
    radius: float  # [m] robot body radius (teammate discs)
    r_safe: float  # [m] safe zone
    half_sec: float  # [rad] theta_sec / 2
    cos_half: float  # cos(theta_sec / 2)
    oa: float  # [m]
    reach: float  # [m] beams beyond never limit the speed
    reach_all: float  # [m] beams any test of the kernel looks at
    v_safe_min: float  # [m/s] a direction is safe at this safe speed
    follow_dist: float  # [m] E/F corridor half-width: the range kept to the obstacle
    follow_lookahead: float  # [m] E/F corridor length
    w_turn: float  # [rad/s] C/D turn-in-place rate
    leave_margin: float  # [m]
    loop_radius: float  # [m]
    loop_winding: float  # [rad]
    loop_min_length: float  # [m]
    loop_anchor_step: float  # [m]
    follow_lost_dist: float  # [m]
    safety_dist: float  # [m]
    disc_horizon: float  # [m] teammates farther than this are not drawn into the scan
    goal_fix_tol: float  # conditioning of the bearing triangulation


class PlannerState(NamedTuple):
    """Per-robot state arrays of the kernel (N rows)."""

    mode: np.ndarray  # (N,) int64
    waiting: np.ndarray  # (N,) bool
    side: np.ndarray  # (N,) int64: +1 follow with the obstacle on the right, -1 on the left
    hit: np.ndarray  # (N, 2) odom position of the current key point [m]
    winding: np.ndarray  # (N,) heading change since following began [rad]
    follow_len: np.ndarray  # (N,) path length since following began [m]
    last: np.ndarray  # (N, 3) previous odometry
    has_last: np.ndarray  # (N,) bool
    g_a: np.ndarray  # (N, 3) triangulation normal matrix [a11, a12, a22]
    g_b: np.ndarray  # (N, 2) triangulation right-hand side
    goal_fix: np.ndarray  # (N,) int64: 0 unknown, 1 triangulated, 2 seen
    goal_xy: np.ndarray  # (N, 2) goal in the odom frame [m]
    nearest: np.ndarray  # (N,) nearest merged range this step [m]
    spin: np.ndarray  # (N,) int64 sense of the current turn in place (0 = none)
    anchors: np.ndarray  # (N, K, 4) follow path marks [x, y, winding, length], a ring
    n_anchors: np.ndarray  # (N,) int64 marks recorded since following began
    free_leave: np.ndarray  # (N,) bool: looped round another boundary; leave without the
    #                         distance condition

    @classmethod
    def zeros(cls, n: int) -> PlannerState:
        """Fresh state of ``n`` robots in standby."""
        return cls(np.zeros(n, np.int64), np.zeros(n, np.bool_), np.zeros(n, np.int64),
                   np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.zeros((n, 3)),
                   np.zeros(n, np.bool_), np.zeros((n, 3)), np.zeros((n, 2)),
                   np.zeros(n, np.int64), np.zeros((n, 2)), np.full(n, np.inf),
                   np.zeros(n, np.int64), np.zeros((n, ANCHORS, 4)), np.zeros(n, np.int64),
                   np.zeros(n, np.bool_))


class TeamArrays(NamedTuple):
    """Detected teammates of each robot, dense (N, K), in each receiver's body frame."""

    valid: np.ndarray  # (N, K) bool
    x: np.ndarray  # (N, K) ahead [m]
    y: np.ndarray  # (N, K) left [m]
    vx: np.ndarray  # (N, K) [m/s]
    vy: np.ndarray  # (N, K) [m/s]
    prio: np.ndarray  # (N, K) int64 robot index
    static: np.ndarray  # (N, K) bool: waiting or static (an obstacle for everyone)

    @classmethod
    def empty(cls, n: int) -> TeamArrays:
        """No teammates for ``n`` robots."""
        z = np.zeros((n, 0))
        return cls(np.zeros((n, 0), np.bool_), z, z, z, z, np.zeros((n, 0), np.int64),
                   np.zeros((n, 0), np.bool_))


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def clip(x, lo, hi):  # pragma: no cover - compiled
    """x clipped to [lo, hi]."""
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
def merge_teammates(i, raw, a0, inc, out, team_valid, team_x, team_y, team_vx, team_vy,
                    team_prio, team_static, prio_i, p):  # pragma: no cover - compiled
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
    for j in range(team_valid.shape[1]):
        if not team_valid[i, j]:
            continue
        if (not team_static[i, j]) and team_prio[i, j] < prio_i:
            continue
        # any teammate still rolling (a moving lower-priority one, or one that has just
        # reached its goal and brakes) is inflated by its stopping distance
        vj = math.hypot(team_vx[i, j], team_vy[i, j])
        r = p.radius + vj * vj / (2.0 * p.a_max) + vj * p.dt
        if math.hypot(team_x[i, j], team_y[i, j]) - r > p.disc_horizon:
            continue
        insert_disc(out, a0, inc, team_x[i, j], team_y[i, j], r, p.radius)
    for k in range(out.shape[0]):
        if out[k] < nearest:
            nearest = out[k]
    return nearest


@njit(cache=True)
def must_wait(i, waiting, own_v, team_valid, team_x, team_y, team_vx, team_vy, team_prio,
              team_static, prio_i, safety_dist):  # pragma: no cover - compiled
    """Collision avoidance (SPEC 6): does robot i wait this step?

    Start waiting when a moving higher-priority teammate within the safety distance is
    approaching (range rate < 0); keep waiting until none is within the safety distance.
    """
    near = False
    approaching = False
    for j in range(team_valid.shape[1]):
        if not team_valid[i, j] or team_static[i, j] or team_prio[i, j] >= prio_i:
            continue
        c = math.hypot(team_x[i, j], team_y[i, j])
        if c < safety_dist:
            near = True
            rate = (team_x[i, j] * (team_vx[i, j] - own_v)
                    + team_y[i, j] * team_vy[i, j]) / max(c, 1e-9)  # [m/s] range rate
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
    return speed_toward(math.cos(phi), math.sin(phi), pts[0], pts[1], pts[2], n, p.r_safe,
                        p.cos_half, p.oa, p.a_max, p.v_max)


@njit(cache=True)
def is_safe(phi, pts, n, p):  # pragma: no cover - compiled
    """Is ``phi`` [rad] a safe direction: safe speed (eq. 2) >= planner.v_safe_min?"""
    return safe_toward(math.cos(phi), math.sin(phi), pts[0], pts[1], pts[2], n, p.r_safe,
                       p.cos_half, p.oa, p.a_max, p.v_safe_min)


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
    (c_phi, s_phi), from the robot up to ``length`` [m] ahead."""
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
                c, sn, pts[0], pts[1], pts[2], n, p.r_safe, p.cos_half, p.oa, p.a_max,
                p.v_safe_min):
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
    v_ahead = speed_toward(1.0, 0.0, pts[0], pts[1], pts[2], n, p.r_safe, p.cos_half, p.oa,
                           p.a_max, p.v_max)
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
        if (st.follow_len[i] - st.anchors[i, j, 3] >= p.loop_min_length
                and math.hypot(x - st.anchors[i, j, 0], y - st.anchors[i, j, 1]) < p.loop_radius
                and -side * (st.winding[i] - st.anchors[i, j, 2]) >= p.loop_winding):
            return True
    return False


@njit(cache=True)
def plan_step(ranges, a0, inc, angles, goal_bearing, goal_dist, odom, speed, active, prio,
              team_valid, team_x, team_y, team_vx, team_vy, team_prio, team_static, st, p,
              out_v, out_w, out_key):  # pragma: no cover - compiled
    """One planner tick for every robot (modes A-F, leave and loop tests, waiting).

    Robots whose B step finds no safe direction get ``out_key`` set and their hit point
    recorded; the caller asks the turn policy and moves them to C or D.
    """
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
        update_goal_fix(i, x, y, yaw + tg, goal_dist[i], st.g_a, st.g_b, st.goal_fix,
                        st.goal_xy, p.goal_fix_tol)
        if (not math.isnan(goal_dist[i])) and goal_dist[i] < p.r_goal:
            st.mode[i] = REACHED
            continue
        st.nearest[i] = merge_teammates(i, ranges[i], a0, inc, merged, team_valid, team_x,
                                        team_y, team_vx, team_vy, team_prio, team_static,
                                        prio[i], p)
        st.waiting[i] = must_wait(i, st.waiting[i], speed[i], team_valid, team_x, team_y,
                                  team_vx, team_vy, team_prio, team_static, prio[i],
                                  p.safety_dist)
        if st.waiting[i]:
            continue  # SPEC 6 collision avoidance: v = w = 0, the mode is kept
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
                if math.isnan(phi):  # key point (SPEC 6): no safe |theta| < pi/2 - theta_1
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
            if (st.goal_fix[i] > 0 or st.free_leave[i]) and side * tg > 0.0:
                closer = st.free_leave[i]
                if st.goal_fix[i] > 0:
                    d_now = math.hypot(st.goal_xy[i, 0] - x, st.goal_xy[i, 1] - y)
                    d_hit = math.hypot(st.goal_xy[i, 0] - st.hit[i, 0],
                                       st.goal_xy[i, 1] - st.hit[i, 1])
                    closer = closer or d_now < d_hit - p.leave_margin
                leave = closer and is_safe(tg, pts, n_pts, p)  # SPEC 6 leave rule
            looped = closes_loop(i, x, y, side, st, p)
            if (to_hit < p.loop_radius and -side * st.winding[i] >= p.loop_winding
                    and st.follow_len[i] >= p.loop_min_length):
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


# --------------------------------------------------------------------------- planner
def planner_params(cfg) -> PlannerParams:
    """Kernel parameters from cfg.planner and cfg.robot (SPEC 6)."""
    pl, r = cfg.planner, cfg.robot
    zone = SafeZone.from_cfg(cfg)
    return PlannerParams(
        dt=zone.dt, k=float(pl.k), theta_0=math.radians(pl.theta_0),
        theta_1=math.radians(pl.theta_1), r_goal=float(pl.r_goal), v_max=float(r.v_max),
        w_max=float(r.w_max), a_max=float(r.a_max), radius=float(r.radius),
        r_safe=zone.r_safe, half_sec=0.5 * zone.theta_sec, cos_half=math.cos(0.5 * zone.theta_sec),
        oa=zone.oa, reach=zone.reach,
        reach_all=max(zone.reach, math.hypot(float(pl.follow_dist), float(pl.follow_lookahead))),
        v_safe_min=float(pl.v_safe_min), follow_dist=float(pl.follow_dist),
        follow_lookahead=float(pl.follow_lookahead), w_turn=float(pl.w_turn),
        leave_margin=float(pl.leave_margin), loop_radius=float(pl.loop_radius),
        loop_winding=math.radians(pl.loop_winding),
        loop_min_length=float(pl.loop_min_length),
        loop_anchor_step=float(pl.loop_anchor_step), follow_lost_dist=float(pl.follow_lost_dist),
        safety_dist=float(pl.safety_dist), disc_horizon=float(pl.follow_lost_dist),
        goal_fix_tol=float(pl.goal_fix_tol))


def check_planner_cfg(cfg) -> None:
    """Refuse planner settings the kernel cannot run with (message names the field)."""
    pl = cfg.planner
    checks = [("rate", pl.rate > 0), ("k", pl.k > 0), ("theta_0", 0 < pl.theta_0 < 90),
              ("theta_1", 0 <= pl.theta_1 < 90), ("r_goal", pl.r_goal > 0),
              ("v_safe_min", 0 < pl.v_safe_min <= cfg.robot.v_max),
              ("follow_dist", pl.follow_dist > 0), ("follow_lookahead", pl.follow_lookahead > 0),
              ("w_turn", pl.w_turn > 0), ("leave_margin", pl.leave_margin > 0),
              ("loop_radius", pl.loop_radius > 0), ("loop_min_length", pl.loop_min_length >= 0),
              ("loop_anchor_step", pl.loop_anchor_step > 0),
              ("loop_winding", 180 < pl.loop_winding <= 360),
              ("follow_lost_dist", pl.follow_lost_dist > 0), ("safety_dist", pl.safety_dist > 0),
              ("goal_fix_tol", pl.goal_fix_tol > 0)]
    for name, ok in checks:
        if not ok:
            raise ValueError(f"config field planner.{name}={pl[name]!r} is out of range")


class DHBugPlanner:
    """DHbug for N robots at once, one ROS-shaped node per row (numba kernel).

    Args:
        n: number of robots.
        cfg: composed config (planner, robot); the default config when None.
        priorities: (n,) priority of each row, lower = higher (the robot indices by default).
    """

    def __init__(self, n: int, cfg=None, priorities: Sequence[int] | None = None) -> None:
        if cfg is None:
            from giwt.config import default_cfg

            cfg = default_cfg()
        check_planner_cfg(cfg)
        self.n = int(n)
        self.params = planner_params(cfg)
        self.priorities = np.asarray(range(self.n) if priorities is None else priorities,
                                     dtype=np.int64)
        if self.priorities.shape != (self.n,):
            raise ValueError(f"priorities must have shape ({self.n},), got {self.priorities.shape}")
        self.state = PlannerState.zeros(self.n)
        self._v = np.zeros(self.n)
        self._w = np.zeros(self.n)
        self._key = np.zeros(self.n, dtype=np.bool_)
        self._angles_key: tuple | None = None
        self._angles = np.zeros(0)

    # ------------------------------------------------------------------ tick
    def step(self, ranges: np.ndarray, angle_min: float, angle_increment: float,
             goal_bearing: np.ndarray, goal_distance: np.ndarray, odom: np.ndarray,
             speed: np.ndarray, team: TeamArrays | None = None,
             active: np.ndarray | None = None,
             decide: Callable[[np.ndarray], Sequence[int]] | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """One tick for all robots; returns the commands (v [m/s], w [rad/s]), (N,) each.

        Args:
            ranges: (N, beams) scans in the body frame [m], +inf = no return.
            angle_min: angle of beam 0 relative to the heading [rad].
            angle_increment: angle between beams [rad].
            goal_bearing: (N,) goal direction relative to the heading [rad].
            goal_distance: (N,) goal distance [m], NaN while the goal is out of view.
            odom: (N, 3) odometry [x, y, yaw] in each robot's odom frame.
            speed: (N,) current forward speeds [m/s].
            team: detected teammates (:class:`TeamArrays`); none when None.
            active: (N,) bool, rows that plan this tick (all when None).
            decide: called once with the indices of the robots at a key point; returns
                their turns, +1 left or -1 right. Required when a key point occurs.
        """
        ranges = _clean(ranges)
        n, beams = ranges.shape
        if n != self.n:
            raise ValueError(f"ranges has {n} rows, the planner {self.n}")
        team = TeamArrays.empty(n) if team is None else team
        active = np.ones(n, np.bool_) if active is None else np.asarray(active, np.bool_)
        key = (float(angle_min), float(angle_increment), beams)
        if self._angles_key != key:
            self._angles_key = key
            self._angles = (angle_min + angle_increment * np.arange(beams) + np.pi) % (
                2 * np.pi) - np.pi
        angles = self._angles
        plan_step(ranges, float(angle_min), float(angle_increment), angles,
                  np.ascontiguousarray(goal_bearing, dtype=np.float64),
                  np.ascontiguousarray(goal_distance, dtype=np.float64),
                  np.ascontiguousarray(odom, dtype=np.float64),
                  np.ascontiguousarray(speed, dtype=np.float64), active, self.priorities,
                  *team, self.state, self.params, self._v, self._w, self._key)
        if self._key.any():
            self.apply_turns(np.flatnonzero(self._key), decide)
        return self._v.copy(), self._w.copy()

    def apply_turns(self, idx: np.ndarray, decide) -> None:
        """Ask the turn policy at a key point and enter C (left) or D (right)."""
        if decide is None:
            raise ValueError(f"robots {idx.tolist()} reached a key point but no turn policy "
                             "was given")
        choices = np.asarray(decide(idx), dtype=np.int64).reshape(-1)
        if choices.shape != idx.shape or not np.isin(choices, (LEFT, RIGHT)).all():
            raise ValueError(f"turn policy returned {choices.tolist()} for robots "
                             f"{idx.tolist()}: expected one of +1 (left) / -1 (right) each")
        p = self.params
        self.state.side[idx] = choices
        self.state.spin[idx] = 0
        self.state.mode[idx] = np.where(choices == LEFT, MODE_C, MODE_D)
        self._v[idx] = 0.0
        self._w[idx] = np.clip(choices * p.w_turn, -p.w_max, p.w_max)

    # ------------------------------------------------------------------ views
    @property
    def modes(self) -> np.ndarray:
        """(N,) int mode codes (see MODE_LETTERS)."""
        return self.state.mode.copy()

    def mode_letters(self, active: np.ndarray | None = None) -> list[str]:
        """Trace letters: the mode, W while waiting, I for an inactive row."""
        out = []
        for i in range(self.n):
            if active is not None and not active[i]:
                out.append(INACTIVE_LETTER)
            elif self.state.waiting[i] and self.state.mode[i] not in (REACHED, UNREACHABLE):
                out.append(WAIT_LETTER)
            else:
                out.append(MODE_LETTERS[self.state.mode[i]])
        return out

    @property
    def finished(self) -> np.ndarray:
        """(N,) bool: goal reached or reported unreachable."""
        mode = self.state.mode
        return (mode == REACHED) | (mode == UNREACHABLE)

    def broadcast_states(self, active: np.ndarray | None = None,
                         speeds: np.ndarray | None = None) -> np.ndarray:
        """(N,) int state each robot broadcasts: 0 moving, 1 waiting, 2 static.

        A robot that was told to stand (v = 0) and has stopped (``speeds`` ~ 0) counts as
        waiting: it is an obstacle to everyone, so a lower-priority teammate does not wait
        for a robot that is itself boxed in (which would deadlock them).
        """
        code = self.state.waiting.astype(np.int64)
        if speeds is not None:
            code[(self._v <= 0.0) & (np.abs(speeds) < 1e-6)] = 1
        code[self.finished] = 2
        if active is not None:
            code[~np.asarray(active, np.bool_)] = 2
        return code


def _clean(ranges) -> np.ndarray:
    """REP 117 ranges as the kernel reads them: NaN -> +inf, -inf -> 0."""
    r = np.asarray(ranges, dtype=np.float64)
    r = r.reshape(1, -1) if r.ndim == 1 else r
    low = r.min() if r.size else 0.0
    if np.isnan(low) or low == -np.inf:  # rare: NaN (invalid) or -inf (too close) present
        r = r.copy()
        r[np.isnan(r)] = np.inf
        r[np.isneginf(r)] = 0.0
    return np.ascontiguousarray(r)


# --------------------------------------------------------------------------- ROS node
class DHBugNode:
    """One robot's DHbug node with ROS's shape: messages in, a Twist out.

    Args:
        index: the robot's index, its priority (lower = higher).
        cfg: composed config; the default config when None.
        turn_policy: called at each key point with a
            :class:`giwt.planner.policies.DecisionContext`; returns +1 (left) or -1
            (right). Defaults to always right.
    """

    def __init__(self, index: int = 0, cfg=None, turn_policy=None) -> None:
        self.index = int(index)
        self.planner = DHBugPlanner(1, cfg, priorities=[self.index])
        self.turn_policy = turn_policy if turn_policy is not None else (lambda ctx: RIGHT)
        self.time = 0.0  # [s]
        self.decisions: list[dict] = []

    def step(self, scan: LaserScan, goal: GoalObservation, odom: Odometry,
             teammates: Sequence[TeammateMessage] = ()) -> Twist:
        """One tick: read the messages, return the velocity command."""
        from giwt.planner.policies import DecisionContext

        team = team_from_messages(teammates)
        ranges = scan.clean_ranges()[None, :]
        dist = np.nan if goal.distance is None else float(goal.distance)

        def decide(idx):
            ctx = DecisionContext(
                index=self.index, time=self.time, pose=np.array([odom.x, odom.y, odom.yaw]),
                ranges=ranges[0], goal_bearing=float(goal.bearing), goal_distance=goal.distance,
                neighbours=tuple(int(t.index) for t in teammates))
            choice = int(self.turn_policy(ctx))
            self.decisions.append({"time": self.time, "pose": ctx.pose.tolist(),
                                   "choice": choice})
            return [choice]

        v, w = self.planner.step(ranges, scan.angle_min, scan.angle_increment,
                                 np.array([goal.bearing]), np.array([dist]),
                                 np.array([[odom.x, odom.y, odom.yaw]]), np.array([odom.v]),
                                 team, None, decide)
        self.time += self.planner.params.dt
        return Twist(float(v[0]), float(w[0]))

    @property
    def mode(self) -> str:
        """Current mode letter (A-F, S standby, W waiting, G reached, U unreachable)."""
        return self.planner.mode_letters()[0]

    @property
    def state(self) -> str:
        """What this node broadcasts to teammates: moving, waiting or static."""
        return (MOVING, WAITING, STATIC)[int(self.planner.broadcast_states()[0])]

    @property
    def reached(self) -> bool:
        """Goal reached."""
        return bool(self.planner.state.mode[0] == REACHED)

    @property
    def unreachable(self) -> bool:
        """The node went all the way round an obstacle: the goal cannot be reached."""
        return bool(self.planner.state.mode[0] == UNREACHABLE)


def team_from_messages(teammates: Sequence[TeammateMessage]) -> TeamArrays:
    """Dense (1, K) :class:`TeamArrays` of one robot's teammate messages."""
    k = len(teammates)

    def column(attr: str) -> np.ndarray:
        return np.array([[float(getattr(t, attr)) for t in teammates]]).reshape(1, k)

    return TeamArrays(np.ones((1, k), np.bool_), column("x"), column("y"), column("vx"),
                      column("vy"),
                      np.array([[int(t.index) for t in teammates]], np.int64).reshape(1, k),
                      np.array([[t.state != MOVING for t in teammates]], np.bool_).reshape(1, k))


def main(show: bool = False, max_steps: int = 600) -> list[str]:
    """Demo: one :class:`DHBugNode` drives round a wall to its goal with the fast lidar.

    The loop is what a thin ROS wrapper does: publish the scan, odometry and goal
    observation, read the Twist, move the robot (here an Euler unicycle step). Returns
    the mode trace; ``show`` plots the path.
    """
    from giwt.config import default_cfg
    from giwt.sensing import goal_observation, make_lidar
    from giwt.world import Box, Robot, Scene

    cfg = default_cfg()
    scene = Scene(size=(8.0, 8.0), obstacles=[Box((4.0, 4.0), (0.4, 4.0), 0.0)],
                  robots=[Robot(np.array([1.5, 4.0]), 0.0, np.array([6.5, 4.2]))])
    lidar = make_lidar(scene, "fast", int(cfg.sensor.beams), float(cfg.sensor.r_fov),
                       float(cfg.sensor.height))
    node = DHBugNode(0, cfg, turn_policy=lambda ctx: LEFT)
    x, y, yaw, v = 1.5, 4.0, 0.0, 0.0
    goal = scene.robots[0].goal
    dt, a_max = node.planner.params.dt, node.planner.params.a_max
    modes, path = [], [(x, y)]
    for _ in range(max_steps):
        scan = LaserScan.from_ranges(lidar.scan(x, y, yaw), lidar.range_max)
        bearing, dist = goal_observation((x, y), goal, scene.geometry(), lidar.r_fov)
        twist = node.step(scan, GoalObservation(wrap_angle(bearing - yaw), dist),
                          Odometry(x, y, yaw, v))
        modes.append(node.mode)
        if node.reached or node.unreachable:
            break
        v = min(max(twist.v, v - a_max * dt), v + a_max * dt)  # the robot's a_max
        x, y, yaw = x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw + twist.w * dt
        path.append((x, y))
    if show:  # pragma: no cover
        import matplotlib.pyplot as plt

        xy = np.array(path)
        plt.plot(xy[:, 0], xy[:, 1])
        plt.gca().set_aspect("equal")
        plt.show()
    return modes
