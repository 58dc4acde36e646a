"""Message types of the DHbug node, shaped like the ROS messages a robot exchanges.

See docs/design.md#planner-and-rollouts.

- :class:`LaserScan` follows ``sensor_msgs/LaserScan`` (angle_min, angle_increment,
  range_min, range_max, ranges; +inf = no return, ROS REP 117).
- :class:`Twist` is the part of ``geometry_msgs/Twist`` a unicycle uses: linear.x -> ``v``,
  angular.z -> ``w``.
- :class:`Odometry` is the pose part of ``nav_msgs/Odometry`` in the robot's own odom frame.
- :class:`GoalObservation` is what a robot knows of its goal: the bearing always, the
  distance only while the goal is in view (docs/design.md#sensing).
- :class:`TeammateMessage` is one teammate as the receiving robot sees it: its relative
  position and velocity in the receiver's body frame, its priority (robot index) and its
  state, plus the optional encoded local-map feature it broadcasts.

A thin ROS wrapper converts the real messages into these and back; nothing here knows of
the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Teammate states, as broadcast in :attr:`TeammateMessage.state`.
MOVING, WAITING, STATIC = "moving", "waiting", "static"
STATES = (MOVING, WAITING, STATIC)


@dataclass(frozen=True)
class LaserScan:
    """A planar scan in the robot's body frame (``sensor_msgs/LaserScan``).

    Attributes:
        ranges: (beams,) ranges [m]; +inf = no return, beam k at angle_min + k inc.
        angle_min: angle of beam 0 relative to the heading [rad] (-pi in this project).
        angle_increment: angle between beams [rad].
        range_min: shortest valid range [m].
        range_max: longest range [m] (the sensing radius r_fov).
    """

    ranges: np.ndarray
    angle_min: float = -math.pi
    angle_increment: float = 2.0 * math.pi / 360
    range_min: float = 0.0
    range_max: float = 2.5

    @classmethod
    def from_ranges(cls, ranges, range_max: float) -> LaserScan:
        """A full-circle scan (angle_min = -pi, increment 2 pi / beams) from its ranges."""
        ranges = np.asarray(ranges, dtype=np.float64).reshape(-1)
        return cls(ranges, -math.pi, 2.0 * math.pi / ranges.size, 0.0, float(range_max))

    def angles(self) -> np.ndarray:
        """Beam angles relative to the heading [rad], (beams,)."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    def clean_ranges(self) -> np.ndarray:
        """Ranges as the planner reads them (REP 117): NaN and values beyond range_max
        -> +inf (no return), -inf (too close to measure) -> 0.
        """
        r = np.array(self.ranges, dtype=np.float64)
        r[np.isnan(r) | (r > self.range_max)] = np.inf
        r[r == -np.inf] = 0.0
        return r


@dataclass(frozen=True)
class Twist:
    """A velocity command (``geometry_msgs/Twist`` linear.x and angular.z).

    Attributes:
        v: forward speed [m/s] (linear.x).
        w: turn rate [rad/s], counter-clockwise positive (angular.z).
    """

    v: float = 0.0
    w: float = 0.0


@dataclass(frozen=True)
class Odometry:
    """The robot's pose and forward speed in its own odom frame (``nav_msgs/Odometry``).

    Attributes:
        x: [m]. y: [m]. yaw: heading [rad]. v: forward speed [m/s].
    """

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    v: float = 0.0


@dataclass(frozen=True)
class GoalObservation:
    """What the robot knows of its goal (docs/design.md#sensing).

    Attributes:
        bearing: goal direction relative to the heading [rad], counter-clockwise positive;
            always known.
        distance: goal distance [m] while the goal is in the FOV and in line of sight,
            else None.
    """

    bearing: float
    distance: float | None = None


@dataclass(frozen=True)
class TeammateMessage:
    """One detected teammate, in the receiving robot's body frame.

    Attributes:
        index: the teammate's robot index, its priority (lower = higher priority).
        x: relative position ahead [m]. y: relative position to the left [m].
        vx: teammate velocity along the receiver's heading [m/s].
        vy: teammate velocity to the receiver's left [m/s].
        state: "moving", "waiting" (collision-avoidance hold) or "static" (done, stopped
            or a standing teammate).
        feature: optional encoded local-map feature the teammate broadcasts
            (docs/design.md#planner-and-rollouts).
    """

    index: int
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0
    state: str = MOVING
    feature: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.state not in STATES:
            raise ValueError(f"TeammateMessage.state={self.state!r}: must be one of {STATES}")
