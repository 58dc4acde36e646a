"""Planner stage: the DHbug node, its messages, the safe zone and turn policies.

See docs/design.md#planner-and-rollouts and, for the safe zone,
docs/design.md#key-points-and-labels.

- :class:`DHBugNode` (:mod:`giwt.planner.node`) is one robot's node with ROS's shape
  (LaserScan, odometry, goal observation and teammate messages in; a Twist out);
  :class:`DHBugPlanner` (:mod:`giwt.planner.dhbug`) runs the same numba kernel
  (:mod:`giwt.planner.kernels`) for a whole team at once (the simulator's path).
- :class:`SafeZone` holds l(theta) and the safe speed of the paper's eqs. 1-2.
- :func:`make_policy` builds a turn policy: left, right, random, astar, cnn, sage, gat, giwt.
"""

from giwt.planner.dhbug import (
    LEFT,
    MODE_LETTERS,
    RIGHT,
    DHBugPlanner,
    PlanInputs,
    PlannerParams,
    PlannerState,
    PlanOutputs,
    TeamArrays,
    planner_params,
)
from giwt.planner.messages import GoalObservation, LaserScan, Odometry, TeammateMessage, Twist
from giwt.planner.node import DHBugNode, team_from_messages
from giwt.planner.policies import (
    MODEL_POLICIES,
    POLICIES,
    AstarTurn,
    DecisionContext,
    ExpertOracle,
    FixedTurn,
    ModelTurn,
    PolicyError,
    RandomTurn,
    TurnPolicy,
    WorldSnapshot,
    make_policy,
)
from giwt.planner.safe_zone import SafeZone

__all__ = [
    "LEFT",
    "MODEL_POLICIES",
    "MODE_LETTERS",
    "POLICIES",
    "RIGHT",
    "AstarTurn",
    "DHBugNode",
    "DHBugPlanner",
    "DecisionContext",
    "ExpertOracle",
    "FixedTurn",
    "GoalObservation",
    "LaserScan",
    "ModelTurn",
    "Odometry",
    "PlanInputs",
    "PlanOutputs",
    "PlannerParams",
    "PlannerState",
    "PolicyError",
    "RandomTurn",
    "SafeZone",
    "TeamArrays",
    "TeammateMessage",
    "Twist",
    "TurnPolicy",
    "WorldSnapshot",
    "make_policy",
    "planner_params",
    "team_from_messages",
]
