"""The planner node's I/O logic without rospy: message intake, faults, one tick.

:class:`NodeCore` holds one robot's latest scan, odometry, goal, map and teammate
messages and turns them into the planner's ROS-shaped messages for
:class:`giwt.planner.DHBugNode`, which holds all the planning. What it adds is what a robot
meets and a simulator does not:

- a scan whose beam count or angle range differs from ``sensor``: one error naming both,
  zero velocity (never drive on a scan the planner would misread);
- a scan or odometry older than ``ros.stale_after`` (or none yet): zero velocity until
  fresh data arrives;
- no goal yet, or a goal inside an obstacle of the known map: zero velocity and a log line;
- NaN / +inf / -inf ranges: kept for :meth:`giwt.planner.LaserScan.clean_ranges`
  (REP 117: NaN = invalid and +inf = no return both read as no return, -inf = too close
  reads 0).

The goal distance is known only while the goal is within r_fov and in line of sight
(docs/design.md#sensing); on a robot, line of sight is read from the scan: the beam nearest
the goal bearing reaches the goal. Teammates are detected the same way: within r_fov, the
beam toward the teammate reaching its centre, or its body with
``sensor.robots_in_scan: true`` (a real lidar sees teammates; the simulator does not draw
them, docs/design.md#robots-in-the-scan).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from giwt.planner import (
    MODEL_POLICIES,
    DHBugNode,
    GoalObservation,
    Odometry,
    PolicyError,
    TeammateMessage,
    Twist,
    make_policy,
)
from giwt.ros.convert import STATE_NAMES, ScanMismatch, TeamState, scan_from_msg, wrap

log = logging.getLogger("giwt.ros")
ZERO = Twist(0.0, 0.0)


def build_turn(cfg, policy: str | None, checkpoint=None, scene=None, seed: int = 0):
    """The node's turn policy: a named one, or a checkpoint's model.

    Returns:
        (policy or None, :class:`giwt.ros.features.SharedFeatureModel` or None).

    Raises:
        PolicyError: unknown policy, a model policy without checkpoint, a missing or
            unreadable checkpoint, one whose map size or range disagrees with the lidar,
            ``astar`` without the scene it plans on.
    """
    if checkpoint is not None:
        from giwt.ros.features import SharedFeatureModel

        model = SharedFeatureModel(checkpoint, cfg)
        if policy is not None and policy != model.name:
            raise PolicyError(
                f"--policy {policy!r} but checkpoint {checkpoint} holds model {model.name!r}"
            )
        return None, model
    if policy is None:
        raise PolicyError("give --policy NAME or --checkpoint PATH")
    if policy in MODEL_POLICIES:
        raise PolicyError(f"policy {policy!r} needs a trained model: use --checkpoint PATH")
    if policy == "astar" and scene is None:
        raise PolicyError("policy 'astar' (the expert) plans on the map: give --scene FILE")
    return make_policy(policy, scene=scene, seed=seed, cfg=cfg), None


class NodeCore:
    """One robot's node state between ROS callbacks; every method is called under a lock.

    Args:
        index: robot index, its priority (lower = higher).
        cfg: composed config.
        policy: a :class:`giwt.planner.TurnPolicy`, or None with ``model``.
        model: a :class:`giwt.ros.features.SharedFeatureModel`, or None.
        lockstep: plan tick t only once the scan, the odometry and every teammate's team
            message of time t are in (a lock-stepped simulator); otherwise plan on each
            scan with the latest data (a robot).
        team_size: robots on the team topic (lockstep waits for all of them).
    """

    def __init__(
        self, index: int, cfg, policy=None, model=None, lockstep: bool = False, team_size: int = 1
    ) -> None:
        self.index, self.cfg = int(index), cfg
        self.policy, self.model = policy, model
        self.lockstep, self.team_size = bool(lockstep), int(team_size)
        s = cfg.sensor
        self.beams, self.r_fov = int(s.beams), float(s.r_fov)
        self.r_com = float(cfg.comm.r_com)
        self.radius = float(cfg.robot.radius)
        # a teammate in the scan (a robot's lidar sees it) ends its own beam at its body
        self.body = self.radius if bool(s.robots_in_scan) else 0.0
        self.stale_after = float(cfg.ros.stale_after)
        self.period = 1.0 / float(cfg.planner.rate)
        self.node = DHBugNode(self.index, cfg=cfg, turn_policy=self._decide)
        self.scan = self.scan_stamp = None
        self.odom: Odometry | None = None
        self.odom_stamp = None
        self.goal: np.ndarray | None = None
        self.goal_error: str | None = None
        self.grid = None  # (occupied (H, W) bool, origin (2,), resolution)
        self.team: dict[int, TeamState] = {}
        self.scan_error: str | None = None
        self.last_plan = -math.inf
        self.team_sent = None
        self.feature = None
        self.records: list[dict] = []
        self.decisions: list[dict] = []
        self._said: set[str] = set()
        self._tick = None  # (stamp, goal obs, teammates) of the tick being planned

    # ------------------------------------------------------------------ logging
    def say(self, level: int, key: str, text: str) -> None:
        """Log ``text`` once per ``key`` until the condition clears (:meth:`clear`)."""
        if key not in self._said:
            self._said.add(key)
            log.log(level, "robot %d: %s", self.index, text)

    def clear(self, key: str) -> None:
        """The condition ``key`` is over: log it again when it comes back."""
        self._said.discard(key)

    # ------------------------------------------------------------------ intake
    def on_scan(self, msg, stamp: float) -> None:
        """A ``sensor_msgs/LaserScan``: checked against the configured lidar, kept."""
        try:
            self.scan = scan_from_msg(msg, self.beams, self.r_fov)
        except ScanMismatch as err:
            self.scan, self.scan_error = None, str(err)
            self.say(logging.ERROR, "scan", str(err))
            return
        self.scan_error = None
        self.clear("scan")
        self.scan_stamp = float(stamp)

    def on_odom(self, odom: Odometry, stamp: float) -> None:
        """The robot's odometry in the shared frame."""
        self.odom, self.odom_stamp = odom, float(stamp)

    def on_goal(self, xy) -> None:
        """A new goal: the planner restarts on it; a goal inside an obstacle is refused."""
        xy = np.asarray(xy, dtype=np.float64)
        if self.goal is not None and np.array_equal(xy, self.goal):
            return
        if self.goal is not None:
            self.node = DHBugNode(self.index, cfg=self.cfg, turn_policy=self._decide)
        self.goal = xy
        self.goal_error = None
        self.clear("goal")
        self.check_goal()
        log.info("robot %d: goal (%.3f, %.3f)", self.index, xy[0], xy[1])

    def on_map(self, occupied: np.ndarray, origin, resolution: float) -> None:
        """The known occupancy map (``nav_msgs/OccupancyGrid``, row = y)."""
        self.grid = (np.asarray(occupied, bool), np.asarray(origin, float), float(resolution))
        self.check_goal()

    def on_team(self, s: TeamState) -> None:
        """A team message (own messages are ignored)."""
        if s.index != self.index:
            self.team[s.index] = s

    def check_goal(self) -> None:
        """Refuse a goal the robot's body cannot occupy on the known map."""
        if self.goal is None or self.grid is None:
            return
        occ, origin, res = self.grid
        g = (self.goal - origin) / res
        r = int(math.ceil(self.radius / res)) + 1
        j0, i0 = int(math.floor(g[0])), int(math.floor(g[1]))
        h, w = occ.shape
        inside = not (0 <= i0 < h and 0 <= j0 < w)
        for i in range(max(i0 - r, 0), min(i0 + r + 1, h)):
            for j in range(max(j0 - r, 0), min(j0 + r + 1, w)):
                if occ[i, j] and math.hypot(j + 0.5 - g[0], i + 0.5 - g[1]) * res < self.radius:
                    inside = True
        if inside:
            self.goal_error = (
                f"goal ({self.goal[0]:.3f}, {self.goal[1]:.3f}) lies inside an "
                f"obstacle or off the map (clearance < robot.radius="
                f"{self.radius} m): holding still"
            )

    # ------------------------------------------------------------------ gating
    def blocked(self, now: float) -> str | None:
        """Why the robot must stand this tick (None when it may plan)."""
        if self.scan_error is not None:
            return "scan"
        if self.goal is None:
            self.say(
                logging.WARNING, "goal", "no goal yet (waiting on the goal topic): holding still"
            )
            return "goal"
        if self.goal_error is not None:
            self.say(logging.ERROR, "goal", self.goal_error)
            return "goal"
        for name, stamp in (("scan", self.scan_stamp), ("odometry", self.odom_stamp)):
            if stamp is None or now - stamp > self.stale_after:
                age = "none received" if stamp is None else f"{now - stamp:.2f} s old"
                self.say(
                    logging.WARNING,
                    f"stale {name}",
                    f"{name} stale ({age} > ros.stale_after={self.stale_after} s): holding still",
                )
                return "stale"
        self.clear("stale scan")
        self.clear("stale odometry")
        return None

    def ready(self) -> bool:
        """Lockstep: the scan, the odometry and every teammate's message of one tick are in."""
        if self.scan_stamp is None or self.odom_stamp != self.scan_stamp:
            return False
        if self.scan_stamp <= self.last_plan:
            return False
        t = self.scan_stamp
        return all(
            j in self.team and self.team[j].stamp >= t
            for j in range(self.team_size)
            if j != self.index
        )

    def due(self) -> bool:
        """Free-running: a new scan at least about one planner period after the last tick."""
        return self.scan_stamp is not None and (
            self.scan_stamp - self.last_plan >= 0.75 * self.period
        )

    # ------------------------------------------------------------------ team topic
    def team_state(self) -> TeamState | None:
        """This robot's team message of the current scan (once per scan), or None."""
        if self.scan is None or self.odom is None or self.team_sent == self.scan_stamp:
            return None
        if self.lockstep and self.odom_stamp != self.scan_stamp:
            return None
        o = self.odom
        state = int(self.node.planner.broadcast_states(speeds=np.array([o.v]))[0])
        self.feature = None
        if self.model is not None and self.goal is not None:
            self.feature = self.model.encode(self.scan.clean_ranges(), (o.x, o.y, o.yaw), self.goal)
        self.team_sent = self.scan_stamp
        return TeamState(self.index, self.scan_stamp, o.x, o.y, o.yaw, o.v, state, self.feature)

    # ------------------------------------------------------------------ tick
    def visible(self, ranges: np.ndarray, bearing: float, dist: float, body: float) -> bool:
        """Line of sight from the scan: the beam nearest ``bearing`` reaches ``dist - body``."""
        k = int(round((bearing + math.pi) / (2.0 * math.pi / self.beams))) % self.beams
        return bool(ranges[k] >= dist - body)

    def observe(self, ranges: np.ndarray) -> tuple[GoalObservation, list[TeammateMessage]]:
        """Goal observation and detected teammates in the body frame (docs/design.md#sensing)."""
        o = self.odom
        dx, dy = self.goal[0] - o.x, self.goal[1] - o.y
        bearing = float((np.arctan2(dy, dx) - o.yaw + np.pi) % (2 * np.pi) - np.pi)
        dist = float(np.hypot(dx, dy))
        seen = dist <= self.r_fov and self.visible(ranges, bearing, dist, 0.0)
        goal = GoalObservation(bearing, dist if seen else None)
        ci, si = math.cos(o.yaw), math.sin(o.yaw)
        mates = []
        for j in sorted(self.team):
            s = self.team[j]
            if self.lockstep and s.stamp != self.scan_stamp:
                continue
            if not self.lockstep and self.scan_stamp - s.stamp > self.stale_after:
                continue
            rx, ry = s.x - o.x, s.y - o.y
            d = math.hypot(rx, ry)
            if not (
                d < self.r_fov
                and self.visible(ranges, wrap(math.atan2(ry, rx) - o.yaw), d, self.body)
            ):
                continue
            wx, wy = s.v * math.cos(s.yaw), s.v * math.sin(s.yaw)
            mates.append(
                TeammateMessage(
                    j,
                    ci * rx + si * ry,
                    -si * rx + ci * ry,
                    ci * wx + si * wy,
                    -si * wx + ci * wy,
                    STATE_NAMES[s.state],
                    s.feature,
                )
            )
        return goal, mates

    def plan(self, now: float) -> tuple[Twist, str | None]:
        """One tick: (command, None) or (zero, the reason the robot stands)."""
        why = self.blocked(now)
        stamp = self.scan_stamp
        if why is not None:
            if stamp is not None:
                self.last_plan = max(self.last_plan, stamp)
            return ZERO, why
        self.last_plan = stamp
        ranges = self.scan.clean_ranges()
        goal, mates = self.observe(ranges)
        self._tick = (stamp, ranges, goal, mates)
        was_done = self.node.reached or self.node.unreachable
        twist = self.node.step(self.scan, goal, self.odom, mates)
        self.records.append(
            {
                "stamp": round(stamp, 6),
                "mode": self.node.mode,
                "pose": [self.odom.x, self.odom.y, self.odom.yaw],
                "v": twist.v,
                "w": twist.w,
            }
        )
        if not was_done and self.node.reached:
            log.info("robot %d: goal reached at t=%.2f s", self.index, stamp)
        if not was_done and self.node.unreachable:
            log.warning(
                "robot %d: goal unreachable (went all the way round): holding still", self.index
            )
        return twist, None

    def _decide(self, ctx) -> int:
        """The turn at a key point (called by DHBugNode); logged and recorded."""
        stamp, ranges, goal, mates = self._tick
        o = self.odom
        pose = (o.x, o.y, o.yaw)
        if self.model is not None:
            feats = [
                (self.team[m.index].x, self.team[m.index].y, self.team[m.index].yaw, m.feature)
                for m in mates
                if m.feature is not None and math.hypot(m.x, m.y) < self.r_com
            ]
            own = (
                self.feature
                if self.feature is not None
                else self.model.encode(ranges, pose, self.goal)
            )
            choice = self.model.decide(ranges, pose, self.goal, own, feats)
        else:
            choice = int(self.policy(dataclasses.replace(ctx, goal_xy=self.goal)))
        self.decisions.append(
            {
                "stamp": round(stamp, 6),
                "pose": list(pose),
                "choice": choice,
                "neighbours": [m.index for m in mates],
            }
        )
        log.info(
            "robot %d: key point at t=%.2f s pose (%.3f, %.3f, %.3f): turn %s",
            self.index,
            stamp,
            o.x,
            o.y,
            o.yaw,
            "left" if choice > 0 else "right",
        )
        return choice

    def record(self) -> dict:
        """JSON-safe record of the run: the decisions and the per-tick trace (ROS stamps)."""
        return {
            "index": self.index,
            "reached": self.node.reached,
            "unreachable": self.node.unreachable,
            "decisions": self.decisions,
            "ticks": self.records,
        }
