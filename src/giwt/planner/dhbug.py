"""DHbug: the fundamental planner of GIWT for a whole team at once.

See docs/design.md#planner-and-rollouts.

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
- Leaving an obstacle (docs/design.md#planner-and-rollouts): the goal must be on the free
  side (goal and obstacle on opposite sides, the paper's rule), the direction to the goal
  must be safe, and the robot must be closer to the goal than the point where it met this
  obstacle by ``planner.leave_margin`` (DistBug / Bug2). Each leave point is closer to the
  goal than the last hit point and motion in B never moves away from the goal, so hit
  distances strictly decrease and a reachable goal is reached given time.
  ``planner.leave_rule=paper`` drops the distance condition (and the goal fix it needs):
  the paper's rule alone, for comparison; it gives up that guarantee.
- Loops: back within ``planner.loop_radius`` of the hit point after turning
  ``planner.loop_winding`` round the obstacle (and driving ``planner.loop_min_length``)
  reports the goal *unreachable*. A loop closed round another boundary (the follower
  slipped onto a neighbouring obstacle) lifts the distance condition once; a second
  such loop reports unreachable.
- A robot with no safe direction at all (boxed in, mostly by teammates) holds still.

The robot has no global position (docs/design.md#sensing): the goal distance needed by the
leave rule is the odometry-frame goal fix, triangulated from the bearings seen along the
path (exact once the robot has moved off the line to the goal) or read directly while in
view.

Collision avoidance (docs/design.md#planner-and-rollouts): priority by robot index (lower =
higher priority). A robot that sees a moving higher-priority teammate approach within
``planner.safety_dist`` waits until every such teammate is beyond that distance; every other
detected teammate (lower-priority, waiting, standing or done) is drawn into the planner's
own copy of the scan as a disc, inflated by its stopping distance while it still moves, when
the disc lies within ``planner.disc_horizon``. A robot that stands (told v = 0 and stopped)
broadcasts "waiting", so nobody waits for a robot that is itself blocked.

Sources: Xu et al., "Distance histogram bug" (DH-bug); Lumelsky and Stepanov, Bug2;
Kamon and Rivlin, DistBug; the GIWT paper, Section III-B.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from giwt.planner.kernels import (
    INACTIVE_LETTER,
    LEFT,
    MODE_C,
    MODE_D,
    MODE_LETTERS,
    REACHED,
    RIGHT,
    UNREACHABLE,
    WAIT_LETTER,
    broadcast_codes,
    plan_step,
)
from giwt.planner.safe_zone import SafeZone

__all__ = [
    "LEFT",
    "MODE_LETTERS",
    "REACHED",
    "RIGHT",
    "UNREACHABLE",
    "DHBugPlanner",
    "PlanInputs",
    "PlanOutputs",
    "PlannerParams",
    "PlannerState",
    "TeamArrays",
    "planner_params",
]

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
    leave_distance: bool  # planner.leave_rule == "distbug": the distance condition applies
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
        return cls(
            np.zeros(n, np.int64),
            np.zeros(n, np.bool_),
            np.zeros(n, np.int64),
            np.zeros((n, 2)),
            np.zeros(n),
            np.zeros(n),
            np.zeros((n, 3)),
            np.zeros(n, np.bool_),
            np.zeros((n, 3)),
            np.zeros((n, 2)),
            np.zeros(n, np.int64),
            np.zeros((n, 2)),
            np.full(n, np.inf),
            np.zeros(n, np.int64),
            np.zeros((n, ANCHORS, 4)),
            np.zeros(n, np.int64),
            np.zeros(n, np.bool_),
        )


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
        return cls(
            np.zeros((n, 0), np.bool_),
            z,
            z,
            z,
            z,
            np.zeros((n, 0), np.int64),
            np.zeros((n, 0), np.bool_),
        )


class PlanInputs(NamedTuple):
    """What every robot reads in one tick: scans, goal observations, odometry (N rows)."""

    ranges: np.ndarray  # (N, beams) scans in the body frame [m], +inf = no return
    angle_min: float  # [rad] beam 0 relative to the heading
    angle_increment: float  # [rad]
    angles: np.ndarray  # (beams,) beam angles wrapped to [-pi, pi) [rad]
    goal_bearing: np.ndarray  # (N,) goal direction relative to the heading [rad]
    goal_distance: np.ndarray  # (N,) [m], NaN while the goal is out of view
    odom: np.ndarray  # (N, 3) [x, y, yaw] in each robot's odom frame
    speed: np.ndarray  # (N,) current forward speeds [m/s]
    active: np.ndarray  # (N,) bool rows that plan this tick
    priorities: np.ndarray  # (N,) int64, lower = higher priority


class PlanOutputs(NamedTuple):
    """The commands of one tick, written by the kernel (N rows)."""

    v: np.ndarray  # (N,) [m/s]
    w: np.ndarray  # (N,) [rad/s]
    key: np.ndarray  # (N,) bool: at a key point, the turn policy decides


# --------------------------------------------------------------------------- planner
# --------------------------------------------------------------------------- planner
def planner_params(cfg) -> PlannerParams:
    """Kernel parameters from cfg.planner and cfg.robot (docs/design.md#planner-and-rollouts)."""
    pl, r = cfg.planner, cfg.robot
    zone = SafeZone.from_cfg(cfg)
    return PlannerParams(
        dt=zone.dt,
        k=float(pl.k),
        theta_0=math.radians(pl.theta_0),
        theta_1=math.radians(pl.theta_1),
        r_goal=float(pl.r_goal),
        v_max=float(r.v_max),
        w_max=float(r.w_max),
        a_max=float(r.a_max),
        radius=float(r.radius),
        r_safe=zone.r_safe,
        half_sec=0.5 * zone.theta_sec,
        cos_half=math.cos(0.5 * zone.theta_sec),
        oa=zone.oa,
        reach=zone.reach,
        reach_all=max(zone.reach, math.hypot(float(pl.follow_dist), float(pl.follow_lookahead))),
        v_safe_min=float(pl.v_safe_min),
        follow_dist=float(pl.follow_dist),
        follow_lookahead=float(pl.follow_lookahead),
        w_turn=float(pl.w_turn),
        leave_distance=str(pl.leave_rule) == "distbug",
        leave_margin=float(pl.leave_margin),
        loop_radius=float(pl.loop_radius),
        loop_winding=math.radians(pl.loop_winding),
        loop_min_length=float(pl.loop_min_length),
        loop_anchor_step=float(pl.loop_anchor_step),
        follow_lost_dist=float(pl.follow_lost_dist),
        safety_dist=float(pl.safety_dist),
        disc_horizon=float(pl.disc_horizon),
        goal_fix_tol=float(pl.goal_fix_tol),
    )


class DHBugPlanner:
    """DHbug for N robots at once, one ROS-shaped node per row (numba kernel).

    Args:
        n: number of robots.
        cfg: composed config (planner, robot; validated by :func:`giwt.config.validate_cfg`).
        priorities: (n,) priority of each row, lower = higher (the robot indices by default).
    """

    def __init__(self, n: int, cfg, priorities: Sequence[int] | None = None) -> None:
        self.n = int(n)
        self.params = planner_params(cfg)
        self.priorities = np.asarray(
            range(self.n) if priorities is None else priorities, dtype=np.int64
        )
        if self.priorities.shape != (self.n,):
            raise ValueError(f"priorities must have shape ({self.n},), got {self.priorities.shape}")
        self.state = PlannerState.zeros(self.n)
        self._out = PlanOutputs(np.zeros(self.n), np.zeros(self.n), np.zeros(self.n, np.bool_))
        self._angles_key: tuple | None = None
        self._angles = np.zeros(0)

    # ------------------------------------------------------------------ tick
    def step(
        self,
        ranges: np.ndarray,
        angle_min: float,
        angle_increment: float,
        goal_bearing: np.ndarray,
        goal_distance: np.ndarray,
        odom: np.ndarray,
        speed: np.ndarray,
        team: TeamArrays | None = None,
        active: np.ndarray | None = None,
        decide: Callable[[np.ndarray], Sequence[int]] | None = None,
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
                2 * np.pi
            ) - np.pi
        angles = self._angles
        inputs = PlanInputs(
            ranges,
            float(angle_min),
            float(angle_increment),
            angles,
            np.ascontiguousarray(goal_bearing, dtype=np.float64),
            np.ascontiguousarray(goal_distance, dtype=np.float64),
            np.ascontiguousarray(odom, dtype=np.float64),
            np.ascontiguousarray(speed, dtype=np.float64),
            active,
            self.priorities,
        )
        out = self._out
        plan_step(inputs, team, self.state, self.params, out)
        if out.key.any():
            self.apply_turns(np.flatnonzero(out.key), decide)
        return out.v.copy(), out.w.copy()

    def apply_turns(self, idx: np.ndarray, decide) -> None:
        """Ask the turn policy at a key point and enter C (left) or D (right)."""
        if decide is None:
            raise ValueError(
                f"robots {idx.tolist()} reached a key point but no turn policy was given"
            )
        choices = np.asarray(decide(idx), dtype=np.int64).reshape(-1)
        if choices.shape != idx.shape or not np.isin(choices, (LEFT, RIGHT)).all():
            raise ValueError(
                f"turn policy returned {choices.tolist()} for robots "
                f"{idx.tolist()}: expected one of +1 (left) / -1 (right) each"
            )
        p = self.params
        self.state.side[idx] = choices
        self.state.spin[idx] = 0
        self.state.mode[idx] = np.where(choices == LEFT, MODE_C, MODE_D)
        self._out.v[idx] = 0.0
        self._out.w[idx] = np.clip(choices * p.w_turn, -p.w_max, p.w_max)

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

    def broadcast_states(
        self, active: np.ndarray | None = None, speeds: np.ndarray | None = None
    ) -> np.ndarray:
        """(N,) int state each robot broadcasts: 0 moving, 1 waiting, 2 static.

        A robot that was told to stand (v = 0) and has stopped (``speeds`` ~ 0) counts as
        waiting: it is an obstacle to everyone, so a lower-priority teammate does not wait
        for a robot that is itself boxed in (which would deadlock them).
        """
        code = np.empty(self.n, dtype=np.int64)
        none = np.zeros(self.n)
        broadcast_codes(
            self.state.mode,
            self.state.waiting,
            self._out.v,
            none if speeds is None else np.ascontiguousarray(speeds, np.float64),
            speeds is not None,
            none.astype(np.bool_) if active is None else np.ascontiguousarray(active, np.bool_),
            active is not None,
            code,
        )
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
