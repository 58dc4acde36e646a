"""``python -m giwt.bench [lidar|astar|expert|train|sim|all]``: speed ratios side by side.

Each benchmark runs the project's kernel and its baseline in this one process, on the
same inputs, and prints the throughput of both and their ratio (SPEC 9). Nothing here
asserts a time; the README records the printed figures.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def bench_lidar(seed: int = 0) -> dict:
    """Fast caster against pybullet ``rayTestBatch``: rays/s on the same scene and rays."""
    from giwt.sensing import benchmark_lidar
    from giwt.world import generate_scene

    return benchmark_lidar(generate_scene("C", "I", seed), n_poses=2000, beams=360, seed=seed)


def bench_astar(seed: int = 0) -> dict:
    """Numba A* against the plain-Python heapq A*: queries/s on the same 400 x 400 grids."""
    from giwt.expert import benchmark_shortest_path

    return benchmark_shortest_path(n_queries=20, size=400, seed=seed)


def bench_expert(seed: int = 0, scenes: int = 3) -> dict:
    """Expert samples/s of the data stage (pybullet lidar, key points, labels, graphs)."""
    from giwt.config import compose_cfg
    from giwt.data.generate import expert_samples, store_attrs
    from giwt.data.store import GraphStore
    from giwt.world import generate_scene

    cfg = compose_cfg(["logger.enabled=false"])
    out = {}
    for task in ("I", "II"):
        store = GraphStore(attrs=store_attrs(cfg))
        expert_samples(generate_scene("C", task, 10_000 + seed), 0, cfg, store)  # warm-up
        store = GraphStore(attrs=store_attrs(cfg))
        t0 = time.perf_counter()
        for k in range(scenes):
            expert_samples(generate_scene("C", task, 20_000 + seed + k), k, cfg, store)
        dt = time.perf_counter() - t0
        out[f"task{task}_samples_per_s"] = len(store) / dt
        out[f"task{task}_samples_per_scene"] = len(store) / scenes
    return out


def bench_train(seed: int = 0) -> dict:
    """Training throughput (graphs/s, forward + backward + step) of each model on the CPU."""
    import torch

    from giwt.config import compose_cfg
    from giwt.models import benchmark_throughput

    cfg = compose_cfg()
    torch.set_num_threads(int(cfg.trainer.threads))
    widths = list(cfg.model.encoder_channels)
    return {name: benchmark_throughput(name, seed=seed, encoder_channels=widths)
            for name in ("cnn", "sage", "gat", "giwt")}


def bench_sim(seed: int = 0) -> dict:
    """Real-time factor of a Task II episode, 15 moving robots, policy ``right``."""
    from giwt.sim import benchmark_rtf

    return benchmark_rtf(seed=seed)


BENCHES = {"lidar": bench_lidar, "astar": bench_astar, "expert": bench_expert,
           "train": bench_train, "sim": bench_sim}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def main(argv: list[str] | None = None) -> dict:
    """Run the chosen benchmarks and print one JSON line each."""
    parser = argparse.ArgumentParser(prog="python -m giwt.bench", description=__doc__)
    parser.add_argument("which", nargs="*", default=["all"], choices=[*BENCHES, "all"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    names = list(BENCHES) if "all" in args.which else args.which
    results = {}
    for name in names:
        t0 = time.perf_counter()
        results[name] = _jsonable(BENCHES[name](seed=args.seed))
        results[name]["bench_seconds"] = round(time.perf_counter() - t0, 2)
        print(json.dumps({name: results[name]}), flush=True)
    return results


if __name__ == "__main__":
    main()
