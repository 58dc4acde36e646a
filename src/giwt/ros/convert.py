"""Conversion between ROS 1 messages and the planner's ROS-shaped messages.

Only standard message types are used, so nothing needs a catkin build:

- ``sensor_msgs/LaserScan`` <-> :class:`giwt.planner.LaserScan`;
- ``nav_msgs/Odometry`` -> :class:`giwt.planner.Odometry` (yaw from the quaternion);
- ``geometry_msgs/Twist`` <- :class:`giwt.planner.Twist` (linear.x = v, angular.z = w);
- the **team topic** ``std_msgs/Float64MultiArray``, one message per robot and tick, laid
  out as ``data = [index, stamp, x, y, yaw, v, state, F, f_0 ... f_{F-1}]``:
  robot index (its priority), ROS time of the tick [s], pose in the shared frame
  (``ros.frame_id``) [m, m, rad], forward speed [m/s], broadcast state (0 moving,
  1 waiting, 2 static: done or standing), the feature length F (0 without a model) and the
  encoded local-map feature. ``layout.dim[0].label`` is :data:`TEAM_LAYOUT` and its size
  the length of ``data``.

Message classes are imported where they are used, so this module imports without ROS.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from giwt.planner import LaserScan, Odometry, Twist

#: Label of ``layout.dim[0]`` of every team message (the layout version).
TEAM_LAYOUT = "giwt_team_v1"
#: Fields before the feature in a team message.
TEAM_HEADER = 8
#: Broadcast state codes (as :meth:`giwt.planner.DHBugPlanner.broadcast_states`).
STATE_NAMES = ("moving", "waiting", "static")


class TeamState(NamedTuple):
    """One robot's team message, decoded."""

    index: int
    stamp: float  # [s]
    x: float  # [m] shared frame
    y: float  # [m]
    yaw: float  # [rad]
    v: float  # [m/s]
    state: int  # 0 moving, 1 waiting, 2 static
    feature: np.ndarray | None  # (F,) float32, or None without a model


class ScanMismatch(ValueError):
    """A scan whose beam count or angle range differs from the configured lidar."""


def stamp_of(msg) -> float:
    """ROS header stamp [s] of a stamped message."""
    return msg.header.stamp.to_sec()


def yaw_of(q) -> float:
    """Heading [rad] of a planar quaternion (rotation about z)."""
    return (
        2.0 * math.atan2(q.z, q.w)
        if (q.x == 0.0 and q.y == 0.0)
        else math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    )


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def check_scan(msg, beams: int, r_fov: float, tol: float = 1e-5) -> None:
    """Refuse a scan whose beams or angles differ from the configured full-circle lidar.

    The planner's lidar has ``sensor.beams`` beams from angle_min = -pi by 2 pi / beams
    (docs/design.md#sensing). The check tolerates float32 rounding of the message's angles.

    Raises:
        ScanMismatch: the message names both geometries.
    """
    inc = 2.0 * math.pi / beams
    n = len(msg.ranges)
    ok = (
        n == beams
        and abs(msg.angle_min + math.pi) <= tol
        and abs(msg.angle_increment - inc) <= tol / beams * 10
    )
    if not ok:
        span = math.degrees(msg.angle_increment * n)
        raise ScanMismatch(
            f"scan has {n} beams from angle_min={msg.angle_min:.6f} rad by "
            f"angle_increment={msg.angle_increment:.6f} rad ({span:.2f} deg), but the "
            f"configured lidar (sensor.beams={beams}) has {beams} beams from "
            f"{-math.pi:.6f} rad by {inc:.6f} rad (360 deg); refusing to drive"
        )


def scan_from_msg(msg, beams: int, r_fov: float) -> LaserScan:
    """The planner's LaserScan of a checked ``sensor_msgs/LaserScan``.

    The angles are the configured lidar's exact ones (the message's float32 angles agree
    with them, :func:`check_scan`); ranges beyond r_fov read +inf, as for a lidar of
    range r_fov; NaN and -inf are kept for :meth:`LaserScan.clean_ranges` (REP 117).
    """
    check_scan(msg, beams, r_fov)
    ranges = np.asarray(msg.ranges, dtype=np.float64)
    return LaserScan(ranges, -math.pi, 2.0 * math.pi / beams, 0.0, float(r_fov))


def scan_to_msg(ranges: np.ndarray, lidar, stamp, frame_id: str):
    """A ``sensor_msgs/LaserScan`` of one simulated scan."""
    from sensor_msgs.msg import LaserScan as LaserScanMsg

    msg = LaserScanMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.angle_min = lidar.angle_min
    msg.angle_max = lidar.angle_max
    msg.angle_increment = lidar.angle_increment
    msg.range_min = lidar.range_min
    msg.range_max = lidar.range_max
    msg.ranges = np.asarray(ranges, dtype=np.float32).tolist()
    return msg


def odom_from_msg(msg) -> Odometry:
    """The planner's Odometry (pose in the message's frame, forward speed)."""
    p = msg.pose.pose
    return Odometry(
        float(p.position.x),
        float(p.position.y),
        yaw_of(p.orientation),
        float(msg.twist.twist.linear.x),
    )


def odom_to_msg(pose, v: float, w: float, stamp, frame_id: str, child: str):
    """A ``nav_msgs/Odometry`` of a simulated pose [x, y, yaw] and speeds [m/s, rad/s]."""
    from nav_msgs.msg import Odometry as OdometryMsg

    msg = OdometryMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(pose[0]), float(pose[1])
    msg.pose.pose.orientation.z = math.sin(0.5 * float(pose[2]))
    msg.pose.pose.orientation.w = math.cos(0.5 * float(pose[2]))
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
    return msg


def goal_from_msg(msg) -> np.ndarray:
    """Goal position (2,) [m] of a ``geometry_msgs/PoseStamped``."""
    return np.array([msg.pose.position.x, msg.pose.position.y], dtype=np.float64)


def goal_to_msg(xy, stamp, frame_id: str):
    """A ``geometry_msgs/PoseStamped`` at goal ``xy`` [m]."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y = float(xy[0]), float(xy[1])
    msg.pose.orientation.w = 1.0
    return msg


def twist_to_msg(t: Twist):
    """``geometry_msgs/Twist`` of a planner Twist (linear.x = v, angular.z = w)."""
    from geometry_msgs.msg import Twist as TwistMsg

    msg = TwistMsg()
    msg.linear.x, msg.angular.z = float(t.v), float(t.w)
    return msg


def twist_from_msg(msg) -> tuple[float, float]:
    """(v [m/s], w [rad/s]) of a ``geometry_msgs/Twist``."""
    return float(msg.linear.x), float(msg.angular.z)


def pack_team(s: TeamState) -> list[float]:
    """The ``data`` of a team message (layout in the module docstring)."""
    feat = [] if s.feature is None else np.asarray(s.feature, dtype=np.float64).tolist()
    return [
        float(s.index),
        float(s.stamp),
        float(s.x),
        float(s.y),
        float(s.yaw),
        float(s.v),
        float(s.state),
        float(len(feat)),
        *feat,
    ]


def unpack_team(data) -> TeamState:
    """Decode a team message's ``data``; a malformed one raises ValueError."""
    d = np.asarray(data, dtype=np.float64)
    if d.size < TEAM_HEADER or not np.isfinite(d[:TEAM_HEADER]).all():
        raise ValueError(
            f"team message: {d.size} values, need at least {TEAM_HEADER} finite header values"
        )
    n_feat = int(d[7])
    if n_feat < 0 or d.size != TEAM_HEADER + n_feat or int(d[6]) not in (0, 1, 2):
        raise ValueError(
            f"team message: {d.size} values with F={n_feat} and "
            f"state={d[6]}: layout {TEAM_LAYOUT} expects 8 + F values, state 0-2"
        )
    feat = d[TEAM_HEADER:].astype(np.float32) if n_feat else None
    return TeamState(
        int(d[0]), float(d[1]), float(d[2]), float(d[3]), float(d[4]), float(d[5]), int(d[6]), feat
    )


def team_to_msg(s: TeamState):
    """``std_msgs/Float64MultiArray`` of a team state."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    data = pack_team(s)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=TEAM_LAYOUT, size=len(data), stride=len(data))]
    msg.data = data
    return msg


def team_from_msg(msg) -> TeamState:
    """Decode a team message; one of another layout raises ValueError."""
    dims = msg.layout.dim
    if not dims or dims[0].label != TEAM_LAYOUT:
        raise ValueError(f"team message layout {[d.label for d in dims]}: expected {TEAM_LAYOUT!r}")
    return unpack_team(msg.data)
