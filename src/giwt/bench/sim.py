"""``python -m giwt.bench sim``: real-time factor of a Task II rollout.

See docs/design.md#performance-targets.

The target is an RTF of 200 for 15 moving robots. The same episode is run with and
without the expert labelling every decision (``sim.expert_labels``); the labels are only
recorded, so both runs drive the same trajectories, which the report checks.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import OmegaConf, open_dict

from giwt.sim import run_episode


def benchmark_rtf(cfg: Any, seed: int = 0, sim_seconds: float = 60.0) -> dict:
    """Real-time factor (simulated s per wall s) of a Task II episode, policy ``right``.

    The scene is ``generate_scene("C", "II", seed)`` with its 15 robots all moving. The
    kernels are compiled (and the expert grid of the scene built) by a short warm-up
    episode first, so the number is the steady rollout speed; ``rtf_no_expert`` is the
    same episode without labelling the decisions.

    Args:
        cfg: composed config of the episode.
        seed: seed of the generated scene.
        sim_seconds: simulated time of each timed episode [s].

    Returns:
        dict with ``rtf``, ``rtf_no_expert``, ``sim_time_s``, ``wall_s``, ``robots``,
        ``reached``, ``collisions``, ``decisions``, ``seed``, ``target_rtf`` and
        ``same_trajectories`` (True when the unlabelled run drove exactly the same paths).
    """
    from giwt.world import generate_scene

    scene = generate_scene("C", "II", seed, cfg)
    run_episode(scene, "right", moving="all", max_time=2.0, cfg=cfg)  # compile, build the grid
    res = run_episode(scene, "right", moving="all", max_time=sim_seconds, cfg=cfg)
    bare_cfg = OmegaConf.create(OmegaConf.to_container(cfg))
    with open_dict(bare_cfg):
        bare_cfg.sim.expert_labels = False
    bare = run_episode(scene, "right", moving="all", max_time=sim_seconds, cfg=bare_cfg)
    same = all(
        np.array_equal(a.trajectory, b.trajectory)
        for a, b in zip(res.robots, bare.robots, strict=True)
    )
    return {
        "rtf": res.sim_time / res.wall_time,
        "rtf_no_expert": bare.sim_time / bare.wall_time,
        "sim_time_s": res.sim_time,
        "wall_s": res.wall_time,
        "robots": len(res.robots),
        "reached": sum(r.reached for r in res.robots),
        "collisions": res.collisions,
        "decisions": sum(len(r.decisions) for r in res.robots),
        "seed": seed,
        "target_rtf": 200.0,
        "same_trajectories": bool(same),
    }


def run(cfg: Any, seed: int = 0) -> dict:
    """Real-time factor of a Task II episode, 15 moving robots, policy ``right``."""
    return benchmark_rtf(cfg, seed=seed)
