"""Synthetic star graphs in the data stage's sample format, and a training benchmark.

The graphs serve the model tests and :func:`benchmark_throughput` (SPEC 9 style: the
benchmark measures, it asserts nothing).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch_geometric.data import Batch, Data

#: glibc ``mallopt`` parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def grid_cell(dx: float, dy: float, r_fov: float, cells: int = 7) -> int:
    """Index (row-major, row = y) of the cell of a ``cells x cells`` grid over
    ``[-r_fov, r_fov]^2`` holding the offset (dx, dy) [m]; the centre is ``cells**2 // 2``."""
    size = 2.0 * r_fov / cells
    col = min(max(int(math.floor((dx + r_fov) / size)), 0), cells - 1)
    row = min(max(int(math.floor((dy + r_fov) / size)), 0), cells - 1)
    return row * cells + col


def star_graph(
    maps: np.ndarray | torch.Tensor,
    offsets: Sequence[Sequence[float]],
    r_fov: float,
    y: int,
) -> Data:
    """One sample: node 0 the deciding robot, node j >= 1 a neighbour at ``offsets[j-1]``.

    Args:
        maps: local maps ``(nodes, C, S, S)`` of 0/1 values (stored as uint8).
        offsets: the (dx, dy) [m] of each neighbour in the goal frame.
        r_fov: perception radius [m] of the 7 x 7 cell grid.
        y: label, 0 = left, 1 = right.
    """
    maps = torch.as_tensor(np.asarray(maps), dtype=torch.uint8)
    n_nb = maps.shape[0] - 1
    if len(offsets) != n_nb:
        raise ValueError(f"{maps.shape[0]} maps need {n_nb} neighbour offsets, got {len(offsets)}")
    off = np.asarray(offsets, dtype=np.float64).reshape(n_nb, 2)
    cells = [grid_cell(0.0, 0.0, r_fov)] + [grid_cell(dx, dy, r_fov) for dx, dy in off]
    return Data(
        x=maps,
        edge_index=torch.stack([torch.arange(1, n_nb + 1), torch.zeros(n_nb, dtype=torch.long)]),
        dist=torch.as_tensor(np.hypot(off[:, 0], off[:, 1]), dtype=torch.float32),  # [m]
        bearing=torch.as_tensor(np.arctan2(off[:, 1], off[:, 0]), dtype=torch.float32),  # [rad]
        cell=torch.as_tensor(cells, dtype=torch.long),
        y=torch.tensor([int(y)]),
    )


def random_graph(
    rng: np.random.Generator,
    nodes: int,
    map_size: int,
    r_fov: float,
    in_channels: int = 2,
) -> Data:
    """A star graph of random 0/1 maps, neighbours uniform in the disc of radius r_fov."""
    maps = rng.random((nodes, in_channels, map_size, map_size)) < 0.3
    radius = r_fov * np.sqrt(rng.uniform(0.01, 1.0, nodes - 1))  # [m]
    angle = rng.uniform(-np.pi, np.pi, nodes - 1)  # [rad]
    offsets = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    return star_graph(maps, offsets, r_fov, int(rng.integers(2)))


def tune_cpu_allocator(threshold_bytes: int = 1 << 30) -> bool:
    """Keep large freed buffers in the glibc heap instead of returning them to the OS.

    The encoder's activations (tens of MB a batch) are otherwise ``mmap``-ed and page-
    faulted afresh on every step, which costs about a fifth of a CPU training step.
    Process-wide; call it once in a training or benchmark process. Returns whether glibc
    accepted the settings (False on other C libraries, where it does nothing).
    """
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, threshold_bytes)) and bool(
        mallopt(_M_TRIM_THRESHOLD, threshold_bytes)
    )


def benchmark_throughput(
    name: str,
    n_graphs: int = 256,
    batch_size: int = 64,
    nodes_per_graph: int = 3,
    seed: int = 0,
    **overrides: Any,
) -> dict[str, Any]:
    """Training throughput of model ``name`` on the CPU: graphs/s of forward, backward and
    Adam step, on random batches of the sample format (one warm-up batch not counted).

    Args:
        name: cnn | sage | gat | giwt.
        n_graphs: graphs timed (rounded up to whole batches).
        batch_size: graphs per batch.
        nodes_per_graph: nodes of each star graph (1 = no neighbours).
        seed: seeds the weights and the graphs.
        **overrides: model config keys, e.g. ``encoder_channels=[4, 8, 16]``.

    Returns:
        ``graphs_per_s``, ``nodes_per_s``, ``seconds``, and the settings measured
        (threads = ``torch.get_num_threads()``).
    """
    from giwt.models.build import build_model_from_cfg, model_cfg

    tune_cpu_allocator()
    torch.manual_seed(seed)
    cfg = model_cfg(name, **overrides)
    model = build_model_from_cfg(cfg)
    map_size, r_fov = int(cfg["map_size"]), float(cfg["r_fov"])
    rng = np.random.default_rng(seed)
    n_batches = max(1, math.ceil(n_graphs / batch_size))
    batches = [
        Batch.from_data_list(
            [random_graph(rng, nodes_per_graph, map_size, r_fov) for _ in range(batch_size)]
        )
        for _ in range(n_batches + 1)
    ]
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    model.train()
    t0 = 0.0
    for k, batch in enumerate(batches):
        if k == 1:  # the first batch warms up allocator and kernels
            t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        loss = torch.nn.functional.cross_entropy(model(batch), batch.y)
        loss.backward()
        opt.step()
    seconds = time.perf_counter() - t0
    graphs = n_batches * batch_size
    return {
        "model": name,
        "graphs_per_s": graphs / seconds,
        "nodes_per_s": graphs * nodes_per_graph / seconds,
        "seconds": seconds,
        "graphs": graphs,
        "batch_size": batch_size,
        "nodes_per_graph": nodes_per_graph,
        "threads": torch.get_num_threads(),
        "encoder_channels": list(model.encoder.channels),
        "parameters": sum(p.numel() for p in model.parameters()),
    }
