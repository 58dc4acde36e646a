"""``python -m giwt.bench astar``: the numba A* against the plain-Python heapq A*.

See docs/design.md#performance-targets.

Both planners answer the same queries on the same grids: occupancy grids of generated
scenes (map types A, B, C in turn) inflated by r_protect, with random free start/goal
pairs in one connected region and at least half the grid side apart.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy import ndimage

from giwt.expert.astar import shortest_path
from giwt.expert.reference import shortest_path_reference


def make_queries(n_queries: int, size: int, seed: int, cfg) -> list[tuple]:
    """Draw ``(free, start, goal)`` queries on inflated ``size`` x ``size`` scene grids.

    Args:
        n_queries: number of queries; one scene per query, map types A, B, C in turn.
        size: cells per grid side; the resolution is the map side divided by it.
        seed: base seed of the scenes and of the start/goal draws.
        cfg: config to read the world and robot parameters from.
    """
    from giwt.world import generate_scene, occupancy_grid

    rng = np.random.default_rng(seed)
    queries = []
    for k in range(n_queries):
        scene = generate_scene("ABC"[k % 3], "I", seed + k, cfg, count=1)
        res = float(scene.size[0]) / size  # [m]
        free = ~occupancy_grid(scene, res, float(cfg.robot.r_protect))
        labels, _ = ndimage.label(free)  # 4-connected = 8-connected without corner cutting
        cells = np.argwhere(free)
        while True:
            a, b = cells[rng.integers(len(cells), size=2)]
            if labels[tuple(a)] == labels[tuple(b)] and math.dist(a, b) >= size / 2:
                break
        queries.append((free, (int(a[0]), int(a[1])), (int(b[0]), int(b[1]))))
    return queries


def benchmark_shortest_path(
    cfg, n_queries: int = 20, size: int = 400, seed: int = 0, repeats: int = 5
) -> dict:
    """Queries per second of :func:`shortest_path` and of the heapq reference.

    The numba kernel is compiled (or loaded from its cache) before the clock starts. Its
    pass over the queries takes milliseconds, so it is timed ``repeats`` times and the
    median pass is reported (the reference's single pass takes about a second).

    Args:
        cfg: config of the scenes (world, robot).
        n_queries: number of start/goal queries (one generated scene each).
        size: grid side [cells] (400 = the 20 m map at 0.05 m).
        seed: base seed.
        repeats: timed passes of the numba planner over all queries.

    Returns:
        dict with ``n_queries``, ``size``, ``numba_qps``, ``reference_qps``, ``ratio``
        (numba over reference), ``numba_s`` and ``reference_s`` (seconds per pass over
        all queries), and ``lengths_equal`` (True when both agree on every length to 1e-9).
    """
    queries = make_queries(n_queries, size, seed, cfg)
    shortest_path(*queries[0])  # compile / load the cache outside the timing
    passes = []
    for _ in range(max(int(repeats), 1)):
        t0 = time.perf_counter()
        fast = [shortest_path(*q)[1] for q in queries]
        passes.append(time.perf_counter() - t0)
    t_fast = float(np.median(passes))
    t0 = time.perf_counter()
    ref = [shortest_path_reference(*q)[1] for q in queries]
    t_ref = time.perf_counter() - t0
    return {
        "n_queries": n_queries,
        "size": size,
        "numba_qps": n_queries / t_fast,
        "reference_qps": n_queries / t_ref,
        "ratio": t_ref / t_fast,
        "numba_s": t_fast,
        "reference_s": t_ref,
        "lengths_equal": bool(np.allclose(fast, ref, rtol=0.0, atol=1e-9)),
    }


def run(cfg, seed: int = 0) -> dict:
    """Numba A* against the plain-Python heapq A*: queries/s on the same 400 x 400 grids."""
    return benchmark_shortest_path(cfg, n_queries=20, size=400, seed=seed)
