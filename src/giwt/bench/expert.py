"""``python -m giwt.bench expert``: expert samples per second of the data stage.

See docs/design.md#performance-targets.

Each sample is what the data stage does per robot and snapshot: the pybullet lidar, the
key-point test, the A* label and the graph (:func:`giwt.data.generate.expert_samples`).
"""

from __future__ import annotations

import time
from typing import Any


def run(cfg: Any, seed: int = 0, scenes: int = 3) -> dict:
    """Expert samples/s of the data stage (pybullet lidar, key points, labels, graphs)."""
    from giwt.data.generate import expert_samples, store_attrs
    from giwt.data.store import GraphStore
    from giwt.world import generate_scene

    out = {}
    for task in ("I", "II"):
        store = GraphStore(attrs=store_attrs(cfg))
        expert_samples(generate_scene("C", task, 10_000 + seed, cfg), 0, cfg, store)  # warm-up
        store = GraphStore(attrs=store_attrs(cfg))
        t0 = time.perf_counter()
        for k in range(scenes):
            expert_samples(generate_scene("C", task, 20_000 + seed + k, cfg), k, cfg, store)
        dt = time.perf_counter() - t0
        out[f"task{task}_samples_per_s"] = len(store) / dt
        out[f"task{task}_samples_per_scene"] = len(store) / scenes
    return out
