"""Sim stage: the multi-robot simulator and the rollout episodes.

See docs/design.md#planner-and-rollouts.

- :func:`run_episode` rolls out the DHbug team on a scene with a turn policy and returns an
  :class:`EpisodeResult` (per-robot trajectories, mode traces, key-point decisions with the
  expert label, collisions).
- :class:`MultiRobotSim` is the vectorised unicycle simulator with exact collision checks.
- ``python -m giwt.sim scene=PATH policy=NAME [checkpoint=PATH] [moving=all] ...`` prints
  the result as JSON. Its real-time factor is ``python -m giwt.bench sim``; an episode is
  drawn by :func:`giwt.report.episode_plot.plot_episode`.
"""

from giwt.sim.episode import (
    TRACE_LETTERS,
    EpisodeResult,
    RobotResult,
    check_episode_inputs,
    main,
    run_episode,
    ticks_per_plan,
)
from giwt.sim.simulator import MultiRobotSim

__all__ = [
    "TRACE_LETTERS",
    "EpisodeResult",
    "MultiRobotSim",
    "RobotResult",
    "check_episode_inputs",
    "main",
    "run_episode",
    "ticks_per_plan",
]
