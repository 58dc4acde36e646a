"""Expert stage: exact grid shortest paths, key points and turn labels.

See docs/design.md#key-points-and-labels.

- :func:`shortest_path` is the exact 8-connected MovingAI-rules path (numba A* over jump
  points); :func:`shortest_path_reference` is the plain-Python heapq A* it is checked and
  benchmarked against (``python -m giwt.bench astar``, docs/design.md#performance-targets).
- :func:`is_key_point` tells from a lidar scan whether the way to the goal is blocked
  (docs/design.md#key-points).
- :func:`expert_label` / :func:`turn_label` read the side on which the optimal path on
  the r_protect-inflated grid leaves (docs/design.md#expert-label): +1 left, -1 right.
"""

from giwt.expert.astar import shortest_path
from giwt.expert.demo import main
from giwt.expert.keypoints import corridor_hits, is_key_point
from giwt.expert.label import (
    ExpertLabel,
    UnreachableGoalError,
    expert_free_grid,
    expert_label,
    label_from_path,
    snap_to_free,
    turn_label,
)
from giwt.expert.reference import shortest_path_reference

__all__ = [
    "ExpertLabel",
    "UnreachableGoalError",
    "corridor_hits",
    "expert_free_grid",
    "expert_label",
    "is_key_point",
    "label_from_path",
    "main",
    "shortest_path",
    "shortest_path_reference",
    "snap_to_free",
    "turn_label",
]
