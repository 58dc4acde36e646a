"""Timings of the ROS layer: scan -> cmd_vel latency and the bridge's RTF.

``python -m giwt.ros bench [--out DIR]`` runs, each through a live roscore:

- one robot on a wall scene with ``--policy right`` and with a model checkpoint
  (random weights at the configured width: the same compute as a trained one; the node
  encodes its local map every tick for the team topic): the wall time from the bridge
  publishing a tick's scan to it receiving that tick's cmd_vel;
- 15 robots (``generate_scene("C", "II", 0)``), policy right, all lock-stepped: the
  real-time factor (simulated s per wall s) and the per-tick latency.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def summary(record: dict) -> dict:
    """Latency percentiles [ms] (ticks after the first, which waits for start-up)."""
    lat = np.asarray([x for tick in record["latency_s"][1:] for x in tick]) * 1e3
    return {
        "ticks": record["ticks"],
        "rtf": record["rtf"],
        "collisions": record["collisions"],
        "latency_ms_median": float(np.median(lat)),
        "latency_ms_p95": float(np.percentile(lat, 95)),
        "latency_ms_max": float(lat.max()),
    }


def benchmark_ros(out, sim_seconds: float = 20.0) -> dict:
    """Run the three measurements; writes ``bench.json`` under ``out`` and returns it."""
    import torch
    from omegaconf import OmegaConf

    from giwt.config import compose_cfg
    from giwt.models import build_model_from_cfg
    from giwt.ros.launch import run_team
    from giwt.train import save_checkpoint
    from giwt.world import Box, Robot, Scene, generate_scene

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    one = Scene(
        size=(8.0, 8.0),
        obstacles=[Box((4.0, 4.0), (0.4, 3.0), 0.0)],
        robots=[Robot(np.array([1.0, 4.0]), 0.0, np.array([7.0, 4.2]))],
    )
    one.save(out / "one.json")
    mc = OmegaConf.to_container(compose_cfg([]).model, resolve=True)
    torch.manual_seed(0)
    save_checkpoint(out / "model.pt", build_model_from_cfg(mc), mc, {"note": "random weights"})
    team = generate_scene("C", "II", 0, compose_cfg([]))
    team.save(out / "team15.json")
    res = {
        "one_robot_policy_right": summary(
            run_team(out / "one.json", out / "right", ["--policy", "right"], sim_seconds)
        ),
        "one_robot_model": summary(
            run_team(
                out / "one.json",
                out / "model",
                ["--checkpoint", str(out / "model.pt")],
                sim_seconds,
            )
        ),
        "team15_policy_right": summary(
            run_team(out / "team15.json", out / "team15", ["--policy", "right"], sim_seconds)
        ),
        "model": mc["name"],
        "sim_seconds": sim_seconds,
    }
    (out / "bench.json").write_text(json.dumps(res, indent=1))
    return res
