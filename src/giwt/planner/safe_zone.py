"""Safe zone l(theta) and safe speed of the DHbug planner (paper eqs. 1-2).

See docs/design.md#key-points-and-labels.

With planning step dt, top speed v_max and protective radius r_protect:

    d = v_max dt,  r_safe = r_protect + d,  theta_sec = 2 atan(r_protect / d)
    l(theta) = r_safe                                     if |theta| < theta_sec / 2
             = r_safe sin(theta_sec / 2) / sin|theta|     otherwise
    v = min( min_theta sqrt(2 a_max (d(theta) - l(theta))) / cos(theta), v_max )

theta is a beam's angle from the candidate direction; the inner minimum runs over the
beams of the half-plane |theta| < pi/2 around that direction, and a beam with
d(theta) <= l(theta) (an obstacle inside the safe zone) gives speed 0. Beams farther than
``reach = r_safe + v_max^2 / (2 a_max)`` can never bind (l <= r_safe and cos <= 1), so the
kernels only visit the close beams: exact, not an approximation.

Source: the GIWT paper, Section III-B-1 ("Safe Speed Calculation"), after the DHbug
planner of Xu et al., "Distance histogram bug" (DH-bug).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

HALF_PI = 0.5 * math.pi
#: Beams this close to the half-plane's edge count as outside it (|theta| < pi/2 strictly).
EDGE_EPS = 1e-9  # [rad]


@njit(cache=True)
def wrap_angle(a):  # pragma: no cover - compiled
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def zone_length(abs_theta, r_safe, half_sec, oa):  # pragma: no cover - compiled
    """l(theta) [m] of eq. 1 for |theta| = ``abs_theta`` in [0, pi/2]; oa = r_safe sin(half_sec)."""
    if abs_theta < half_sec:
        return r_safe
    return oa / math.sin(abs_theta)


@njit(cache=True)
def collect_close(ranges, reach, close):  # pragma: no cover - compiled
    """Write the indices of beams with range < ``reach`` into ``close``; return their count."""
    n = 0
    for k in range(ranges.shape[0]):
        if ranges[k] < reach:
            close[n] = k
            n += 1
    return n


@njit(cache=True)
def direction_speed(
    ranges, angles, close, n_close, phi, r_safe, half_sec, oa, a_max, v_max
):  # pragma: no cover - compiled
    """Safe speed [m/s] of eq. 2 along direction ``phi`` (body frame) [rad].

    Only the ``n_close`` beams listed in ``close`` are visited (see the module docstring).
    """
    v = v_max
    for c in range(n_close):
        k = close[c]
        a = abs(wrap_angle(angles[k] - phi))
        if a >= HALF_PI - EDGE_EPS:
            continue  # outside the half-plane of this direction
        l_theta = zone_length(a, r_safe, half_sec, oa)
        d = ranges[k]
        if d <= l_theta:
            return 0.0  # an obstacle inside the safe zone
        s = math.sqrt(2.0 * a_max * (d - l_theta)) / math.cos(a)
        if s < v:
            v = s
    return v


#: cos(pi/2 - EDGE_EPS): a beam with cos(theta) at or below this is outside the half-plane.
COS_EDGE = math.sin(EDGE_EPS)


@njit(cache=True)
def close_points(ranges, cos_a, sin_a, reach, pc, ps, pd):  # pragma: no cover - compiled
    """Beams with range < ``reach`` as unit directions (pc, ps) and ranges pd; returns
    their count. cos_a / sin_a are the cosines and sines of the beam angles.
    """
    n = 0
    for k in range(ranges.shape[0]):
        if ranges[k] < reach:
            pc[n] = cos_a[k]
            ps[n] = sin_a[k]
            pd[n] = ranges[k]
            n += 1
    return n


@njit(cache=True)
def speed_toward(
    c_phi, s_phi, pc, ps, pd, n, r_safe, cos_half, oa, a_max, v_max
):  # pragma: no cover - compiled
    """:func:`direction_speed` over precomputed close points, for the direction with
    cosine ``c_phi`` and sine ``s_phi``, without trigonometry per beam.

    cos(theta) = u_k . u_phi decides the half-plane and the sector (|theta| < theta_sec / 2
    iff cos(theta) > cos(theta_sec / 2)); sin|theta| = |u_k x u_phi|.
    """
    v = v_max
    for j in range(n):
        c = pc[j] * c_phi + ps[j] * s_phi
        if c <= COS_EDGE:
            continue
        l_theta = r_safe if c > cos_half else oa / abs(ps[j] * c_phi - pc[j] * s_phi)
        d = pd[j]
        if d <= l_theta:
            return 0.0
        t = math.sqrt(2.0 * a_max * (d - l_theta)) / c
        if t < v:
            v = t
    return v


@njit(cache=True)
def safe_toward(
    c_phi, s_phi, pc, ps, pd, n, r_safe, cos_half, oa, a_max, v_min
):  # pragma: no cover - compiled
    """True when the safe speed (eq. 2) toward (c_phi, s_phi) is at least ``v_min``
    (<= v_max): every beam of the half-plane has 2 a_max (d - l) >= (v_min cos theta)^2.
    """
    for j in range(n):
        c = pc[j] * c_phi + ps[j] * s_phi
        if c <= COS_EDGE:
            continue
        l_theta = r_safe if c > cos_half else oa / abs(ps[j] * c_phi - pc[j] * s_phi)
        d = pd[j]
        if d <= l_theta or 2.0 * a_max * (d - l_theta) < (v_min * c) ** 2:
            return False
    return True


@dataclass(frozen=True)
class SafeZone:
    """The safe zone of one robot (paper eqs. 1-2).

    Args:
        r_protect: protective radius [m].
        v_max: top speed [m/s].
        a_max: acceleration limit [m/s^2].
        dt: planning step [s] (1 / planner.rate).
    """

    r_protect: float
    v_max: float
    a_max: float
    dt: float

    @classmethod
    def from_cfg(cls, cfg) -> SafeZone:
        """Read robot.r_protect, robot.v_max, robot.a_max and 1 / planner.rate."""
        r = cfg.robot
        return cls(
            float(r.r_protect), float(r.v_max), float(r.a_max), 1.0 / float(cfg.planner.rate)
        )

    @property
    def d(self) -> float:
        """Largest advance in one planning step, v_max dt [m]."""
        return self.v_max * self.dt

    @property
    def r_safe(self) -> float:
        """Radius of the sector BOC, r_protect + d [m]."""
        return self.r_protect + self.d

    @property
    def theta_sec(self) -> float:
        """Central angle of the sector, 2 atan(r_protect / d) [rad]."""
        return 2.0 * math.atan2(self.r_protect, self.d)

    @property
    def oa(self) -> float:
        """Half width of the zone's side strip, r_safe sin(theta_sec / 2) [m]."""
        return self.r_safe * math.sin(0.5 * self.theta_sec)

    @property
    def reach(self) -> float:
        """Beams at or beyond this range [m] never limit the speed."""
        return self.r_safe + self.v_max**2 / (2.0 * self.a_max)

    def length(self, theta) -> np.ndarray:
        """l(theta) [m] (eq. 1) for angles |theta| <= pi/2 [rad]; vectorised."""
        a = np.abs(np.asarray(theta, dtype=np.float64))
        with np.errstate(divide="ignore"):
            side = self.oa / np.sin(a)
        return np.where(a < 0.5 * self.theta_sec, self.r_safe, side)

    def speed(self, ranges, angles, direction: float = 0.0) -> float:
        """Safe speed [m/s] (eq. 2) along ``direction`` [rad] of a scan.

        Args:
            ranges: (beams,) ranges [m], +inf = no return.
            angles: (beams,) beam angles in the same frame as ``direction`` [rad].
            direction: candidate direction [rad].
        """
        ranges = np.ascontiguousarray(ranges, dtype=np.float64)
        angles = np.ascontiguousarray(angles, dtype=np.float64)
        close = np.empty(ranges.shape[0], dtype=np.int64)
        n = collect_close(ranges, self.reach, close)
        return float(
            direction_speed(
                ranges,
                angles,
                close,
                n,
                float(direction),
                self.r_safe,
                0.5 * self.theta_sec,
                self.oa,
                self.a_max,
                self.v_max,
            )
        )

    def speeds(self, ranges, angles, directions) -> np.ndarray:
        """Safe speeds [m/s] along several directions [rad]."""
        return np.array([self.speed(ranges, angles, float(p)) for p in np.ravel(directions)])
