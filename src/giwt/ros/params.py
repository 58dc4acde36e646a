"""ROS parameters -> Hydra overrides: a private parameter named like a conf value sets it.

``_planner/r_goal:=0.4`` on the command line, or ``<param name="planner/r_goal"
value="0.4"/>`` inside a launch file's ``<node>``, becomes the override
``planner.r_goal=0.4``; an unknown name is refused by Hydra with its name.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from giwt.tracking import flatten  # nested ROS params -> dotted conf names


def to_overrides(params: Mapping) -> list[str]:
    """Hydra override strings of a private-parameter dict."""
    out = []
    for name, value in sorted(flatten(params).items()):
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (int, float)):
            text = repr(value)
        else:
            text = json.dumps(value)
        out.append(f"{name}={text}")
    return out
