"""The project's simulator as a ROS 1 world: ``python -m giwt.ros sim --scene FILE``.

For every robot i of the scene (namespace ``robot<i>``) the bridge publishes
``/robot<i>/scan`` (sensor_msgs/LaserScan, the ``sensor.backend`` lidar, teammates not
drawn, docs/design.md#robots-in-the-scan), ``/robot<i>/odom`` (nav_msgs/Odometry, the true
pose in ``ros.frame_id`` and the speeds) and, once and latched, ``/robot<i>/goal``
(geometry_msgs/PoseStamped) and ``/map`` (nav_msgs/OccupancyGrid of the scene). It moves the
robots by their ``/robot<i>/cmd_vel`` (geometry_msgs/Twist) through
:class:`giwt.sim.MultiRobotSim`: the same unicycle, limits, sub-steps and collision checks
as :func:`giwt.sim.run_episode`.

It runs in lock-step on simulated time: each tick it publishes ``/clock``, the odometry
and the scans of time t, waits for one cmd_vel and one team message of t from every
robot, then advances 1 / planner.rate. An episode ends as ``run_episode``'s does: when
every robot's team message says it is done (state static), or at ``--max-time``. The
record (``--record``) holds every trajectory up to the tick the last robot finished, the
path lengths, the collisions, and the scan -> cmd_vel latency of every tick.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from giwt.ros.convert import (
    goal_to_msg,
    odom_to_msg,
    scan_to_msg,
    team_from_msg,
    twist_from_msg,
)

log = logging.getLogger("giwt.ros")


def map_msg(scene, resolution: float, frame_id: str, stamp):
    """``nav_msgs/OccupancyGrid`` of the scene (100 = obstacle or wall, 0 = free)."""
    from nav_msgs.msg import OccupancyGrid

    from giwt.world import occupancy_grid

    occ = occupancy_grid(scene, resolution)
    msg = OccupancyGrid()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.info.resolution = resolution
    msg.info.height, msg.info.width = occ.shape
    msg.info.origin.orientation.w = 1.0
    msg.data = np.where(occ, 100, 0).astype(np.int8).ravel().tolist()
    return msg


class SimBridge:
    """Lock-stepped ROS world around :class:`giwt.sim.MultiRobotSim`.

    Args:
        scene: the :class:`giwt.world.Scene`.
        cfg: composed config.
        robots: indices of the robots driven by planner nodes (all when None); the others
            stand still, as teammates.
        publish_goals: publish each driven robot's goal from the scene.
    """

    def __init__(self, scene, cfg, robots=None, publish_goals: bool = True) -> None:
        import rospy
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import OccupancyGrid, Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Float64MultiArray

        from giwt.sim import MultiRobotSim

        self.rospy = rospy
        self.scene, self.cfg = scene, cfg
        self.sim = MultiRobotSim(scene, cfg)
        self.n = self.sim.n
        self.driven = list(range(self.n)) if robots is None else sorted(int(i) for i in robots)
        bad = [i for i in self.driven if not 0 <= i < self.n]
        if bad:
            raise ValueError(f"--robots {bad}: the scene has robots 0..{self.n - 1}")
        self.frame = str(cfg.ros.frame_id)
        self.timeout = float(cfg.ros.lockstep_timeout)
        per = 1.0 / (float(cfg.planner.rate) * self.sim.dt)
        self.per_tick = int(round(per))
        if self.per_tick < 1 or abs(per - self.per_tick) > 1e-6:
            raise ValueError(f"sim.dt={cfg.sim.dt} must divide 1/planner.rate")
        self.cond = threading.Condition()
        self.cmds: dict[int, tuple[float, float]] = {}
        self.cmd_time: dict[int, float] = {}
        self.states: dict[int, tuple[float, int]] = {}
        self.clock = rospy.Publisher("/clock", Clock, queue_size=10)
        latch = dict(queue_size=1, latch=True)
        self.map_pub = rospy.Publisher("/map", OccupancyGrid, **latch)
        self.scan_pub, self.odom_pub, self.goal_pub = {}, {}, {}
        for i in range(self.n):
            ns = f"/robot{i}"
            self.scan_pub[i] = rospy.Publisher(f"{ns}/scan", LaserScan, queue_size=10)
            self.odom_pub[i] = rospy.Publisher(f"{ns}/odom", Odometry, queue_size=10)
            if i in self.driven:
                self.goal_pub[i] = rospy.Publisher(f"{ns}/goal", PoseStamped, **latch)
                rospy.Subscriber(
                    f"{ns}/cmd_vel", Twist, self._on_cmd, callback_args=i, queue_size=100
                )
        rospy.Subscriber(cfg.ros.team_topic, Float64MultiArray, self._on_team, queue_size=1000)
        self.publish_goals = publish_goals
        self.record: dict = {}

    # ------------------------------------------------------------------ callbacks
    def _on_cmd(self, msg, i: int) -> None:
        with self.cond:
            self.cmds[i] = twist_from_msg(msg)
            self.cmd_time[i] = time.perf_counter()
            self.cond.notify_all()

    def _on_team(self, msg) -> None:
        try:
            s = team_from_msg(msg)
        except ValueError:
            return
        with self.cond:
            self.states[s.index] = (s.stamp, s.state)
            self.cond.notify_all()

    def _missing(self, t: float) -> tuple[list[int], list[int]]:
        """Driven robots whose cmd_vel of tick t, and those whose team message of t, is not in.

        A node publishes its team message before its cmd_vel, but on another connection, so
        the cmd_vel can arrive first; reading the finish states then would see them one tick
        late. A robot that has never sent a team message (a node of the user's own that only
        drives) is waited for by its cmd_vel alone. Called under ``self.cond``.
        """
        no_cmd = [i for i in self.driven if i not in self.cmds]
        no_team = [i for i in self.driven if i in self.states and self.states[i][0] < t - 1e-6]
        return no_cmd, no_team

    # ------------------------------------------------------------------ run
    def wait_for_nodes(self) -> None:
        """Block until every driven robot's node subscribes to its scan, odometry and goal."""
        t0 = time.monotonic()
        while True:
            missing = [
                i
                for i in self.driven
                if self.scan_pub[i].get_num_connections() < 1
                or self.odom_pub[i].get_num_connections() < 1
                or (self.publish_goals and self.goal_pub[i].get_num_connections() < 1)
                or self.clock.get_num_connections() < 1
            ]
            if not missing:
                return
            if time.monotonic() - t0 > self.timeout:
                raise TimeoutError(
                    f"no planner node subscribed for robots {missing} within "
                    f"ros.lockstep_timeout={self.timeout} s"
                )
            time.sleep(0.05)

    def publish_static(self, stamp) -> None:
        """The map and the goals (latched)."""
        self.map_pub.publish(
            map_msg(self.scene, float(self.cfg.world.resolution), self.frame, stamp)
        )
        if self.publish_goals:
            for i in self.driven:
                self.goal_pub[i].publish(goal_to_msg(self.sim.goals[i], stamp, self.frame))

    def run(self, max_time: float) -> dict:
        """Run the episode in lock-step; returns the record (see the module docstring)."""
        from rosgraph_msgs.msg import Clock

        rospy, sim = self.rospy, self.sim
        Time = rospy.Time
        self.clock.publish(Clock(clock=Time.from_sec(0.0)))
        self.wait_for_nodes()
        self.publish_static(Time.from_sec(0.0))
        time.sleep(0.5)  # latched goals and the map reach the nodes before tick 0
        n_ticks = int(math.ceil(max_time / (self.per_tick * sim.dt) - 1e-9))
        traj, odometer, latency = [sim.poses.copy()], [sim.odometer.copy()], []
        finish = {}
        wall0 = time.perf_counter()
        tick, t_now = 0, 0.0
        while tick < n_ticks and not rospy.is_shutdown():
            t_now = sim.time
            stamp = Time.from_sec(round(t_now, 9))
            with self.cond:
                self.cmds.clear()
            self.clock.publish(Clock(clock=stamp))
            scans = sim.scan()
            for i in range(self.n):
                self.odom_pub[i].publish(
                    odom_to_msg(
                        sim.poses[i],
                        sim.speeds[i],
                        sim.turn_rates[i],
                        stamp,
                        self.frame,
                        f"robot{i}/base_link",
                    )
                )
            sent = {}
            for i in range(self.n):
                self.scan_pub[i].publish(
                    scan_to_msg(scans[i], sim.lidar, stamp, f"robot{i}/base_link")
                )
                sent[i] = time.perf_counter()
            with self.cond:  # every node's cmd_vel and team message of this tick
                ok = self.cond.wait_for(
                    lambda t_now=t_now: not any(self._missing(t_now)), timeout=self.timeout
                )
                if not ok:
                    no_cmd, no_team = self._missing(t_now)
                    what = (
                        f"no cmd_vel from robots {no_cmd}"
                        if no_cmd
                        else f"no team message of this tick from robots {no_team}"
                    )
                    raise TimeoutError(
                        f"t={t_now:.1f} s: {what} within ros.lockstep_timeout={self.timeout} s"
                    )
                cmds, got = dict(self.cmds), dict(self.cmd_time)
                states = dict(self.states)
            latency.append([got[i] - sent[i] for i in self.driven])
            for i in self.driven:  # the team message of tick t says who finished at t - 1
                st = states.get(i)
                if st is not None and st[1] == 2 and i not in finish:
                    finish[i] = tick - 1
            if len(finish) == len(self.driven):
                break
            v, w = np.zeros(self.n), np.zeros(self.n)
            for i in self.driven:
                v[i], w[i] = cmds[i]
            for _ in range(self.per_tick):
                sim.step(v, w)
            traj.append(sim.poses.copy())
            odometer.append(sim.odometer.copy())
            tick += 1
        wall = time.perf_counter() - wall0
        last = max(finish.values()) if len(finish) == len(self.driven) else len(traj) - 1
        tick_dt = self.per_tick * sim.dt
        robots = []
        for i in range(self.n):
            end = finish.get(i, last)
            robots.append(
                {
                    "index": i,
                    "driven": i in self.driven,
                    "reached": i in finish,
                    "finish_time": round(finish[i] * tick_dt, 6) if i in finish else None,
                    "path_length": float(odometer[last][i]),
                    "trajectory": np.stack(traj[: last + 1])[:, i].round(6).tolist(),
                    "end_tick": end,
                }
            )
        self.record = {
            "robots": robots,
            "collisions": int(sim.collisions),
            "collision_events": [list(e) for e in sim.events],
            "sim_time": round(last * tick_dt, 6),
            "ticks": tick,
            "wall_s": wall,
            "rtf": (tick * tick_dt) / wall if wall > 0 else None,
            "latency_s": latency,
        }
        return self.record


def run_sim(args) -> int:
    """Run the bridge until the episode ends; returns the exit code (2 = bad input)."""
    from giwt.config import compose_cfg
    from giwt.ros.env import import_ros
    from giwt.ros.node import set_sim_time
    from giwt.ros.params import to_overrides
    from giwt.world import Scene, SceneFormatError

    try:
        scene = Scene.load(args.scene)
    except SceneFormatError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rospy = import_ros()
    set_sim_time(True)
    rospy.init_node("giwt_sim", argv=sys.argv, disable_signals=True)
    try:
        cfg = compose_cfg([*args.overrides, *to_overrides(rospy.get_param("~", {}))])
        from giwt.sim import check_episode_inputs

        check_episode_inputs(scene, "all", 0, float(args.max_time or cfg.sim.max_time), cfg)
        bridge = SimBridge(scene, cfg, args.robots)
    except ValueError as err:
        rospy.logfatal(f"giwt sim: {err}")
        print(f"error: {err}", file=sys.stderr)
        return 2
    try:
        record = bridge.run(float(args.max_time or cfg.sim.max_time))
    except (TimeoutError, KeyboardInterrupt) as err:
        rospy.logerr(f"giwt sim: stopped: {err!r}")
        record, code = bridge.record, 1
    else:
        code = 0
        rospy.loginfo(
            f"giwt sim: done at t={record['sim_time']} s, "
            f"{record['collisions']} collisions, rtf {record['rtf']:.2f}"
        )
    if args.record is not None:
        from giwt.utils import atomic_path

        with atomic_path(args.record) as tmp:
            Path(tmp).write_text(json.dumps(record))
    rospy.signal_shutdown("episode over")
    return code
