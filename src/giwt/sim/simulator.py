"""Vectorised multi-robot simulator: unicycle kinematics, lidar, exact collision checks.

See docs/design.md#planner-and-rollouts.

Every robot is a disc of ``robot.radius``. A step applies the limits 0 <= v <= v_max,
|w| <= w_max and |dv/dt| <= a_max to the commands, integrates the unicycle exactly (an arc
of radius v / w over dt), and then checks, for all robots at once, that no two robots
overlap (centre distance < 2 radius) and that no robot touches an obstacle or wall
(clearance < radius). Violations are counted, never corrected: a colliding robot is not
pushed back.

Scans come from the ``sensor.backend`` lidar (``fast`` by default), one ``scan_many`` call
per step for the robots that moved; a robot that has not moved keeps its scan (the scene
is static and teammates are not drawn into scans, docs/design.md#robots-in-the-scan).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from giwt.sensing.raycast import StaticGeometry


@njit(cache=True)
def clearances(points, boxes, circles):  # pragma: no cover - compiled
    """Exact distance [m] from each point (M, 2) to the nearest box or circle, 0 inside.

    boxes (B, 5) [cx, cy, sx, sy, yaw] (walls included), circles (C, 3) [cx, cy, r].
    """
    m = points.shape[0]
    out = np.empty(m)
    for i in range(m):
        px, py = points[i, 0], points[i, 1]
        best = np.inf
        for b in range(boxes.shape[0]):
            c, s = math.cos(boxes[b, 4]), math.sin(boxes[b, 4])
            dx, dy = px - boxes[b, 0], py - boxes[b, 1]
            ex = max(abs(c * dx + s * dy) - 0.5 * boxes[b, 2], 0.0)
            ey = max(abs(-s * dx + c * dy) - 0.5 * boxes[b, 3], 0.0)
            best = min(best, math.hypot(ex, ey))
        for k in range(circles.shape[0]):
            d = math.hypot(px - circles[k, 0], py - circles[k, 1]) - circles[k, 2]
            best = min(best, max(d, 0.0))
        out[i] = best
    return out


@njit(cache=True)
def integrate_unicycle(poses, v, w, dt):  # pragma: no cover - compiled
    """Advance poses (N, 3) in place by constant (v, w) over dt: exact arcs."""
    for i in range(poses.shape[0]):
        th = poses[i, 2]
        if abs(w[i]) > 1e-9:
            r = v[i] / w[i]
            poses[i, 0] += r * (math.sin(th + w[i] * dt) - math.sin(th))
            poses[i, 1] -= r * (math.cos(th + w[i] * dt) - math.cos(th))
        else:
            poses[i, 0] += v[i] * dt * math.cos(th)
            poses[i, 1] += v[i] * dt * math.sin(th)
        th = th + w[i] * dt
        if th < -math.pi or th >= math.pi:  # wrap only when needed: a still robot stays bit-exact
            th = (th + math.pi) % (2.0 * math.pi) - math.pi
        poses[i, 2] = th


@njit(cache=True)
def stale_rows(scanned, poses, stale):  # pragma: no cover - compiled
    """Mark the rows of ``poses`` that differ from ``scanned`` (NaN never matches) and
    return their count.
    """
    count = 0
    for i in range(poses.shape[0]):
        stale[i] = False
        for c in range(poses.shape[1]):
            if not scanned[i, c] == poses[i, c]:
                stale[i] = True
        count += stale[i]
    return count


@njit(cache=True)
def _clip(x, lo, hi):  # pragma: no cover - compiled
    """``np.clip`` of one float: NaN stays NaN, a tie gives the bound."""
    if not math.isnan(x):
        x = x if x > lo else lo
    if not math.isnan(x):
        x = x if x < hi else hi
    return x


@njit(cache=True)
def limit_commands(
    speeds, v_cmd, w_cmd, a_max, v_max, w_max, dt, v, w
):  # pragma: no cover - compiled
    """Fill (v, w) with the commands under the limits: |v - speed| <= a_max dt, then
    0 <= v <= v_max, and |w| <= w_max (each an ``np.clip``).
    """
    dv = a_max * dt
    for i in range(speeds.shape[0]):
        v[i] = _clip(_clip(v_cmd[i], speeds[i] - dv, speeds[i] + dv), 0.0, v_max)
        w[i] = _clip(w_cmd[i], -w_max, w_max)


@njit(cache=True)
def advance(
    poses, speeds, v_cmd, w_cmd, a_max, v_max, w_max, dt, v, w, odometer
):  # pragma: no cover - compiled
    """One step of :meth:`MultiRobotSim.step` before the collision check: the limits into
    (v, w), the exact arcs into ``poses`` and the path lengths into ``odometer``.
    """
    limit_commands(speeds, v_cmd, w_cmd, a_max, v_max, w_max, dt, v, w)
    integrate_unicycle(poses, v, w, dt)
    for i in range(poses.shape[0]):
        odometer[i] += v[i] * dt


@njit(cache=True)
def contact_events(
    poses, radius, boxes, circles, pair_contact, wall_contact, events
):  # pragma: no cover - compiled
    """Update the contact state and list the contacts that start now.

    A pair (i < j) is in contact when its centre distance < 2 radius, a robot when its
    clearance to the obstacles < radius. Rows of ``events`` get (i, j) of each new contact
    (j = -1 for an obstacle); returns their count.
    """
    n = poses.shape[0]
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            touch = math.hypot(poses[i, 0] - poses[j, 0], poses[i, 1] - poses[j, 1]) < 2.0 * radius
            if touch and not pair_contact[i, j]:
                events[count, 0], events[count, 1] = i, j
                count += 1
            pair_contact[i, j] = touch
    clear = clearances(poses[:, :2], boxes, circles)
    for i in range(n):
        touch = clear[i] < radius
        if touch and not wall_contact[i]:
            events[count, 0], events[count, 1] = i, -1
            count += 1
        wall_contact[i] = touch
    return count


class MultiRobotSim:
    """N disc robots with unicycle kinematics in a static scene.

    Args:
        scene: the :class:`giwt.world.Scene` (robots start at their starts and yaws).
        cfg: composed config (robot limits, sensor, sim.dt, world.wall_thickness).
        lidar: a lidar to use (built from cfg.sensor when None).

    Attributes:
        poses: (N, 3) [x, y, yaw]. speeds: (N,) v [m/s]. turn_rates: (N,) w [rad/s].
        odometer: (N,) path length driven [m]. time: [s].
        collisions: number of collision events (a pair starting to overlap, or a robot
            starting to touch an obstacle). events: (time, kind, i, j) of each event.
    """

    def __init__(self, scene, cfg, lidar=None) -> None:
        from giwt.sensing import lidar_from_cfg

        r = cfg.robot
        self.scene = scene
        self.n = len(scene.robots)
        self.radius = float(r.radius)  # [m]
        self.v_max, self.w_max, self.a_max = float(r.v_max), float(r.w_max), float(r.a_max)
        self.dt = float(cfg.sim.dt)  # [s]
        self.geometry = StaticGeometry(
            *scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
        )
        self.lidar = lidar if lidar is not None else lidar_from_cfg(scene, cfg)
        self.poses = np.array(
            [[*rb.start, rb.yaw] for rb in scene.robots], dtype=np.float64
        ).reshape(self.n, 3)
        self.goals = np.array([rb.goal for rb in scene.robots], dtype=np.float64).reshape(self.n, 2)
        self.speeds = np.zeros(self.n)
        self.turn_rates = np.zeros(self.n)
        self.odometer = np.zeros(self.n)
        self.time = 0.0
        self.collisions = 0
        self.events: list[tuple[float, str, int, int]] = []
        self._pair_contact = np.zeros((self.n, self.n), dtype=np.bool_)
        self._wall_contact = np.zeros(self.n, dtype=np.bool_)
        self._events_buf = np.zeros((self.n * (self.n + 1) // 2, 2), dtype=np.int64)
        self._scans: np.ndarray | None = None
        self._scan_poses = np.full((self.n, 3), np.nan)
        self.check_collisions()

    # ------------------------------------------------------------------ sensing
    def scan(self) -> np.ndarray:
        """(N, beams) scans at the current poses; unmoved robots keep their last scan."""
        stale = np.empty(self.n, dtype=np.bool_)
        moved = stale_rows(self._scan_poses, self.poses, stale)
        if self._scans is None:
            self._scans = self.lidar.scan_many(self.poses)
        elif moved:
            self._scans[stale] = self.lidar.scan_many(self.poses[stale])
        if moved:
            self._scan_poses[stale] = self.poses[stale]
        return self._scans

    # ------------------------------------------------------------------ motion
    def apply_limits(self, v_cmd: np.ndarray, w_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commands clipped to the robot limits: v in [0, v_max], |dv| <= a_max dt, |w| <= w_max."""
        v, w = np.empty(self.n), np.empty(self.n)
        limit_commands(
            np.ascontiguousarray(self.speeds, dtype=np.float64),
            self._per_robot(v_cmd),
            self._per_robot(w_cmd),
            self.a_max,
            self.v_max,
            self.w_max,
            self.dt,
            v,
            w,
        )
        return v, w

    def step(self, v_cmd: np.ndarray, w_cmd: np.ndarray) -> int:
        """Advance dt under the commands; returns the number of new collision events."""
        v_cmd, w_cmd = self._per_robot(v_cmd), self._per_robot(w_cmd)
        v, w = np.empty(self.n), np.empty(self.n)  # new arrays: callers may hold the old
        advance(
            self.poses,
            np.ascontiguousarray(self.speeds, dtype=np.float64),
            v_cmd,
            w_cmd,
            self.a_max,
            self.v_max,
            self.w_max,
            self.dt,
            v,
            w,
            self.odometer,
        )
        self.speeds, self.turn_rates = v, w
        self.time += self.dt
        return self.check_collisions()

    def _per_robot(self, command) -> np.ndarray:
        """A command as a contiguous float64 (N,) array (a scalar is broadcast)."""
        c = np.asarray(command, dtype=np.float64)
        if c.shape != (self.n,):
            c = np.broadcast_to(c, (self.n,))
        return np.ascontiguousarray(c)

    # ------------------------------------------------------------------ checks
    def clearances(self) -> np.ndarray:
        """(N,) exact clearance of each robot centre to the obstacles and walls [m]."""
        boxes, circles = self.geometry
        return clearances(np.ascontiguousarray(self.poses[:, :2]), boxes, circles)

    def check_collisions(self) -> int:
        """Count new overlaps (centre distance < 2 radius) and obstacle contacts
        (clearance < radius); returns how many started at this step.
        """
        boxes, circles = self.geometry
        new = contact_events(
            self.poses,
            self.radius,
            boxes,
            circles,
            self._pair_contact,
            self._wall_contact,
            self._events_buf,
        )
        for i, j in self._events_buf[:new]:
            self.events.append(
                (round(self.time, 6), "robot" if j >= 0 else "obstacle", int(i), int(j))
            )
        self.collisions += int(new)
        return int(new)
