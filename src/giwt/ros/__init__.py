"""ROS 1 layer: the DHbug node on rospy, the simulator as a ROS world.

A thin layer over :class:`giwt.planner.DHBugNode`; no planning happens here.

- ``python -m giwt.ros planner --ns robot0 --policy right`` (or ``--checkpoint PATH``):
  one robot's node (:mod:`giwt.ros.node`, its I/O logic in :mod:`giwt.ros.core`).
- ``python -m giwt.ros sim --scene FILE``: :class:`giwt.sim.MultiRobotSim` behind ROS
  topics, lock-stepped on ``/clock`` (:mod:`giwt.ros.bridge`).
- :mod:`giwt.ros.convert`: message conversion and the team-topic layout.
- ``python -m giwt.ros setup``: the .pth that lets this Python import Debian's rospy
  (:mod:`giwt.ros.env`).

Nothing here imports rospy at import time.
"""

from giwt.ros.convert import TEAM_LAYOUT, TeamState, pack_team, unpack_team
from giwt.ros.env import RosUnavailable, import_ros, ros_available, write_pth

__all__ = [
    "TEAM_LAYOUT",
    "RosUnavailable",
    "TeamState",
    "import_ros",
    "pack_team",
    "ros_available",
    "unpack_team",
    "write_pth",
]
