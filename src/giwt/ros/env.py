"""Make Debian's ROS 1 Python packages visible to the project's Python.

Debian ships rospy and the message packages for its system Python 3.11 under
``/usr/lib/python3/dist-packages``; the project runs on its own Python 3.11 (pyenv or a
venv), which does not see that directory. Adding the whole directory would also expose
Debian's copies of unrelated libraries, so :func:`write_pth` links only the ROS packages
into ``<site-packages>/giwt_debian_ros/`` and writes ``giwt_debian_ros.pth`` naming it.
All of them are pure Python (rospy, genpy messages); Debian's pure-Python PyYAML and
pyparsing are linked as fallbacks behind the interpreter's own copies.
``python -m giwt.ros setup`` runs it.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

#: Where Debian installs Python packages for its system interpreter.
DEBIAN_DIST = Path("/usr/lib/python3/dist-packages")
#: The Debian packages rospy and the nodes import (found by tracing the imports).
ROS_PACKAGES = (
    "rospy",
    "rosgraph",
    "roslib",
    "rospkg",
    "genpy",
    "genmsg",
    "catkin",
    "catkin_pkg",
    "roscpp",
    "rosgraph_msgs",
    "std_msgs",
    "sensor_msgs",
    "geometry_msgs",
    "nav_msgs",
    "actionlib_msgs",
)
#: Pure-Python dependencies of those (PyYAML, catkin_pkg's pyparsing). The folder comes
#: after site-packages on sys.path, so this Python's own copies win where installed.
FALLBACKS = ("yaml", "pyparsing")
PTH_NAME = "giwt_debian_ros"


class RosUnavailable(RuntimeError):
    """rospy or the ROS message packages cannot be imported."""


def ros_available() -> bool:
    """True when rospy and the four message packages import and ``roscore`` is on PATH."""
    try:
        import_ros()
    except RosUnavailable:
        return False
    from shutil import which

    return which("roscore") is not None


def import_ros():
    """Import rospy (and check the message packages); the error says how to fix it."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rospy
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
    except ImportError as err:
        raise RosUnavailable(
            f"ROS 1 is not importable from {sys.executable} ({err}). Install it with "
            "`apt-get install ros-core python3-rospy python3-sensor-msgs "
            "python3-geometry-msgs python3-nav-msgs`, then run `python -m giwt.ros setup` "
            "to make Debian's rospy visible to this Python."
        ) from err
    return rospy


def write_pth(site: str | os.PathLike | None = None, dist: Path = DEBIAN_DIST) -> Path:
    """Link the Debian ROS packages into ``site`` and write the .pth that adds them.

    Args:
        site: the site-packages directory (this interpreter's purelib when None).
        dist: Debian's dist-packages directory.

    Returns:
        The .pth file written.
    """
    site = Path(site or sysconfig.get_paths()["purelib"])
    missing = [p for p in ROS_PACKAGES if not (dist / p).is_dir()]
    if missing:
        raise RosUnavailable(
            f"{dist}: missing Debian ROS packages {missing}; install "
            "ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs "
            "python3-nav-msgs with apt first"
        )
    farm = site / PTH_NAME
    farm.mkdir(parents=True, exist_ok=True)
    for name in ROS_PACKAGES + tuple(p for p in FALLBACKS if (dist / p).is_dir()):
        link = farm / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(dist / name, target_is_directory=True)
    pth = site / f"{PTH_NAME}.pth"
    tmp = pth.with_suffix(".pth.tmp")
    tmp.write_text(f"{farm}\n")
    tmp.replace(pth)
    return pth


if __name__ == "__main__":  # `python src/giwt/ros/env.py`: before the package's deps exist
    print(write_pth())
