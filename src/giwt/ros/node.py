"""The DHbug planner as a ROS 1 node: ``python -m giwt.ros planner --ns robot0 ...``.

Topics (``<ns>`` = ``--ns``):

- subscribes ``/<ns>/scan`` (sensor_msgs/LaserScan), ``/<ns>/odom`` (nav_msgs/Odometry),
  ``/<ns>/goal`` (geometry_msgs/PoseStamped), the team topic ``ros.team_topic``
  (std_msgs/Float64MultiArray, layout in :mod:`giwt.ros.convert`) and, if published,
  ``/map`` (nav_msgs/OccupancyGrid, latched) to refuse goals inside obstacles;
- publishes ``/<ns>/cmd_vel`` (geometry_msgs/Twist) once per planner tick, and its team
  message (pose, speed, state, encoded local-map feature) on the team topic.

A tick runs on each scan, at most at ``planner.rate``; a watchdog at ``planner.rate``
publishes zero velocity while the scan or the odometry is stale. With ``--lockstep`` (a
lock-stepped simulator on ``/clock``) a tick waits for the scan, the odometry and every
teammate's message of the same time, so that runs are deterministic. Private parameters
named like conf values override them (:mod:`giwt.ros.params`). Ctrl-C publishes one last
zero Twist and exits.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from giwt.ros.convert import (
    odom_from_msg,
    stamp_of,
    team_from_msg,
    team_to_msg,
    twist_to_msg,
)
from giwt.ros.core import ZERO, NodeCore, build_turn

log = logging.getLogger("giwt.ros")


class RosLogHandler(logging.Handler):
    """Forward the ``giwt.ros`` log records to rosout."""

    def emit(self, record: logging.LogRecord) -> None:
        """Send one record to the rospy logger of its level."""
        import rospy

        fn = {
            logging.DEBUG: rospy.logdebug,
            logging.INFO: rospy.loginfo,
            logging.WARNING: rospy.logwarn,
            logging.ERROR: rospy.logerr,
        }.get(record.levelno, rospy.logfatal)
        fn(self.format(record))


def set_sim_time(flag: bool) -> None:
    """Set ``/use_sim_time`` on the master before ``init_node`` reads it."""
    import rosgraph

    rosgraph.Master("/giwt_setup").setParam("/use_sim_time", bool(flag))


def run_planner(args) -> int:
    """Run one planner node until shutdown; returns the exit code (2 = bad input)."""
    from giwt.config import compose_cfg
    from giwt.planner import POLICIES, PolicyError
    from giwt.ros.env import import_ros
    from giwt.ros.params import to_overrides

    if args.policy is not None and args.policy not in POLICIES:  # refuse before ROS
        print(
            f"error: unknown policy {args.policy!r}: choose one of {', '.join(POLICIES)}",
            file=sys.stderr,
        )
        return 2
    if args.checkpoint is not None and not Path(args.checkpoint).is_file():
        print(f"error: checkpoint {args.checkpoint}: no such file", file=sys.stderr)
        return 2
    rospy = import_ros()
    from geometry_msgs.msg import PoseStamped
    from geometry_msgs.msg import Twist as TwistMsg
    from nav_msgs.msg import OccupancyGrid
    from nav_msgs.msg import Odometry as OdometryMsg
    from sensor_msgs.msg import LaserScan as LaserScanMsg
    from std_msgs.msg import Float64MultiArray

    if args.lockstep:
        set_sim_time(True)
    rospy.init_node(f"giwt_planner_{args.ns}", argv=sys.argv, disable_signals=True)
    log.addHandler(RosLogHandler())
    log.setLevel(logging.INFO)
    log.propagate = False
    try:
        cfg = compose_cfg([*args.overrides, *to_overrides(rospy.get_param("~", {}))])
        scene = None
        if args.scene is not None:
            from giwt.world import Scene

            scene = Scene.load(args.scene)
        policy, model = build_turn(cfg, args.policy, args.checkpoint, scene, args.seed)
    except (PolicyError, ValueError) as err:  # exit before subscribing
        rospy.logfatal(f"giwt planner {args.ns}: {err}")
        print(f"error: {err}", file=sys.stderr)
        rospy.signal_shutdown("bad input")
        return 2
    index = args.index
    core = NodeCore(index, cfg, policy, model, lockstep=args.lockstep, team_size=args.team_size)
    lock = threading.Lock()
    ns = f"/{args.ns.strip('/')}"
    cmd = rospy.Publisher(f"{ns}/cmd_vel", TwistMsg, queue_size=100)
    team_pub = rospy.Publisher(cfg.ros.team_topic, Float64MultiArray, queue_size=100)
    latency: list[float] = []

    def step() -> None:  # under the lock
        s = core.team_state()
        if s is not None:
            team_pub.publish(team_to_msg(s))
        if core.lockstep:
            if not core.ready():
                return
        elif not core.due():
            return
        t0 = core.arrival
        twist, _ = core.plan(rospy.get_time())
        cmd.publish(twist_to_msg(twist))
        latency.append(time.perf_counter() - t0)

    def on_scan(msg) -> None:
        with lock:
            core.arrival = time.perf_counter()
            core.on_scan(msg, stamp_of(msg))
            if core.scan_error is not None:
                cmd.publish(twist_to_msg(ZERO))
                return
            step()

    def on_odom(msg) -> None:
        with lock:
            core.on_odom(odom_from_msg(msg), stamp_of(msg))
            step()

    def on_goal(msg) -> None:
        with lock:
            core.on_goal([msg.pose.position.x, msg.pose.position.y])

    def on_team(msg) -> None:
        try:
            s = team_from_msg(msg)
        except ValueError as err:
            rospy.logwarn_throttle(5.0, f"{ns}: ignoring a team message: {err}")
            return
        with lock:
            core.on_team(s)
            if core.lockstep:
                step()

    def on_map(msg) -> None:
        info = msg.info
        occ = np.asarray(msg.data, dtype=np.int16).reshape(info.height, info.width) >= 50
        with lock:
            core.on_map(occ, (info.origin.position.x, info.origin.position.y), info.resolution)

    def watchdog(_event) -> None:
        with lock:
            why = core.blocked(rospy.get_time())
            if why is not None:
                cmd.publish(twist_to_msg(ZERO))

    core.arrival = time.perf_counter()
    rospy.Subscriber("/map", OccupancyGrid, on_map, queue_size=1)
    rospy.Subscriber(cfg.ros.team_topic, Float64MultiArray, on_team, queue_size=1000)
    rospy.Subscriber(f"{ns}/goal", PoseStamped, on_goal, queue_size=10)
    rospy.Subscriber(f"{ns}/odom", OdometryMsg, on_odom, queue_size=100)
    rospy.Subscriber(f"{ns}/scan", LaserScanMsg, on_scan, queue_size=100)
    if not args.lockstep:  # a lock-stepped simulator never lets data go stale
        rospy.Timer(rospy.Duration(core.period), watchdog)

    def stop(signum, _frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    rospy.loginfo(
        f"giwt planner {ns}: robot {index}, policy "
        f"{model.name if model else args.policy}, lockstep={args.lockstep}"
    )
    try:
        while not rospy.is_shutdown():
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    with lock:  # clean shutdown: one last zero Twist
        cmd.publish(twist_to_msg(ZERO))
        record = core.record()
    time.sleep(0.3)  # let the last message leave before the connections close
    rospy.loginfo(f"giwt planner {ns}: shutting down (published a zero Twist)")
    if args.record is not None:
        record["latency_s"] = latency
        from giwt.utils import atomic_path

        with atomic_path(args.record) as tmp:
            Path(tmp).write_text(json.dumps(record))
    rospy.signal_shutdown("ctrl-c")
    return 0
