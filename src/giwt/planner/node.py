"""The ROS-shaped DHbug node: one robot's messages in, a Twist out.

See docs/design.md#planner-and-rollouts.

:class:`DHBugNode` wraps a one-row :class:`giwt.planner.dhbug.DHBugPlanner`: it reads a
LaserScan, its odometry, the goal observation and its teammates' messages
(:mod:`giwt.planner.messages`) and writes a Twist, as a thin ROS wrapper calls it at
``planner.rate``. :func:`main` is that loop on a tiny hard-coded scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from giwt.planner.dhbug import DHBugPlanner, TeamArrays
from giwt.planner.kernels import LEFT, REACHED, RIGHT, UNREACHABLE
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
from giwt.planner.safe_zone import wrap_angle


class DHBugNode:
    """One robot's DHbug node with ROS's shape: messages in, a Twist out.

    Args:
        index: the robot's index, its priority (lower = higher).
        cfg: composed config (planner, robot).
        turn_policy: called at each key point with a
            :class:`giwt.planner.policies.DecisionContext`; returns +1 (left) or -1
            (right). Defaults to always right.
    """

    def __init__(self, index: int, cfg, turn_policy=None) -> None:
        self.index = int(index)
        self.planner = DHBugPlanner(1, cfg, priorities=[self.index])
        self.turn_policy = turn_policy if turn_policy is not None else (lambda ctx: RIGHT)
        self.time = 0.0  # [s]
        self.decisions: list[dict] = []

    def step(
        self,
        scan: LaserScan,
        goal: GoalObservation,
        odom: Odometry,
        teammates: Sequence[TeammateMessage] = (),
    ) -> Twist:
        """One tick: read the messages, return the velocity command."""
        from giwt.planner.policies import DecisionContext

        team = team_from_messages(teammates)
        ranges = scan.clean_ranges()[None, :]
        dist = np.nan if goal.distance is None else float(goal.distance)

        def decide(idx):
            ctx = DecisionContext(
                index=self.index,
                time=self.time,
                pose=np.array([odom.x, odom.y, odom.yaw]),
                ranges=ranges[0],
                goal_bearing=float(goal.bearing),
                goal_distance=goal.distance,
                neighbours=tuple(int(t.index) for t in teammates),
            )
            choice = int(self.turn_policy(ctx))
            self.decisions.append({"time": self.time, "pose": ctx.pose.tolist(), "choice": choice})
            return [choice]

        v, w = self.planner.step(
            ranges,
            scan.angle_min,
            scan.angle_increment,
            np.array([goal.bearing]),
            np.array([dist]),
            np.array([[odom.x, odom.y, odom.yaw]]),
            np.array([odom.v]),
            team,
            None,
            decide,
        )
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

    return TeamArrays(
        np.ones((1, k), np.bool_),
        column("x"),
        column("y"),
        column("vx"),
        column("vy"),
        np.array([[int(t.index) for t in teammates]], np.int64).reshape(1, k),
        np.array([[t.state != MOVING for t in teammates]], np.bool_).reshape(1, k),
    )


def main(show: bool = False, max_steps: int = 600) -> list[str]:
    """Demo: one :class:`DHBugNode` drives round a wall to its goal with the fast lidar.

    The loop is what a thin ROS wrapper does: publish the scan, odometry and goal
    observation, read the Twist, move the robot (here an Euler unicycle step). Returns
    the mode trace; ``show`` plots the path.
    """
    from giwt.config import compose_cfg
    from giwt.sensing import goal_observation, lidar_from_cfg
    from giwt.world import Box, Robot, Scene

    cfg = compose_cfg([])  # the repository's config: a demo runs outside any pipeline
    scene = Scene(
        size=(8.0, 8.0),
        obstacles=[Box((4.0, 4.0), (0.4, 4.0), 0.0)],
        robots=[Robot(np.array([1.5, 4.0]), 0.0, np.array([6.5, 4.2]))],
    )
    geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
    lidar = lidar_from_cfg(geometry, cfg, backend="fast")
    node = DHBugNode(0, cfg, turn_policy=lambda ctx: LEFT)
    x, y, yaw, v = 1.5, 4.0, 0.0, 0.0
    goal = scene.robots[0].goal
    dt, a_max = node.planner.params.dt, node.planner.params.a_max
    modes, path = [], [(x, y)]
    for _ in range(max_steps):
        scan = LaserScan.from_ranges(lidar.scan(x, y, yaw), lidar.range_max)
        bearing, dist = goal_observation((x, y), goal, geometry, lidar.r_fov)
        twist = node.step(
            scan, GoalObservation(wrap_angle(bearing - yaw), dist), Odometry(x, y, yaw, v)
        )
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
