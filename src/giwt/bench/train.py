"""Training throughput of three paths, side by side in one process on the same batches, for
every model at the ``quick`` and default widths: the old path (fp32, contiguous, eager,
per-graph collate), the layout path (``trainer.precision``, channels-last with the narrow-layer
kernels, index-gather collate, ``trainer.lookup_stem=false``) and the new one (the layout path
with the encoder's lookup stem).

Rounds alternate the paths on the same batches, so CPU time taken by other processes hits
them alike; each path's figure is its best round and each ratio is taken per round
(median). The bench measures, it asserts nothing (docs/design.md#performance-targets).
"""

from __future__ import annotations

import math
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from giwt.data.dataset import GraphBatcher
from giwt.data.store import GRAPH_FIELDS, GraphStore
from giwt.train.allocator import tune_cpu_allocator
from giwt.train.runtime import Runtime, pick_device, resolve_precision

MODELS = ("cnn", "sage", "gat", "giwt")


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far [MB] (``ru_maxrss``)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / 1024.0 if sys.platform != "darwin" else rss / 2**20


def synthetic_store(
    n_graphs: int, nodes_per_graph: int, map_size: int, r_fov: float, seed: int = 0
) -> GraphStore:
    """A store of ``n_graphs`` star graphs of random 0/1 uint8 maps and neighbour offsets,
    in the data stage's columnar format (what training reads).
    """
    rng = np.random.default_rng(seed)
    nodes = n_graphs * nodes_per_graph
    edges = n_graphs * (nodes_per_graph - 1)
    radius = r_fov * np.sqrt(rng.uniform(0.01, 1.0, edges))  # [m]
    store = GraphStore(attrs={"r_fov": r_fov, "map_size": map_size})
    store.maps = (rng.random((nodes, 2, map_size, map_size)) < 0.3).astype(np.uint8)
    store.cell = rng.integers(0, 49, nodes).astype(np.int8)
    store.robot_ids = np.arange(nodes, dtype=np.int16) % nodes_per_graph
    store.dist = radius.astype(np.float32)
    store.bearing = rng.uniform(-np.pi, np.pi, edges).astype(np.float32)
    store.node_ptr = np.arange(0, nodes + 1, nodes_per_graph, dtype=np.int64)
    store.meta = {
        k: np.zeros((n_graphs, 2) if k in ("pos", "goal") else n_graphs, dtype=t)
        for k, t in GRAPH_FIELDS.items()
    }
    store.meta["y"] = rng.integers(0, 2, n_graphs).astype(np.int64)
    return store.finalize()


def graph_r_fov(model: dict) -> float:
    """The lidar range [m] of a model's synthetic graphs: its own ``r_fov``, or the
    sensor's for a model that does not read one (the CNN sees node 0 only).
    """
    if "r_fov" in model:
        return float(model["r_fov"])
    from giwt.config import compose_cfg

    return float(compose_cfg([]).sensor.r_fov)


class _Path:
    """One model trained along one path: its collate, runtime, encoder stem and optimizer."""

    def __init__(
        self,
        name: str,
        cfg: dict,
        store: GraphStore,
        rt: Runtime,
        old: bool,
        seed: int,
        compile_model: bool = False,
    ):
        from giwt.models import build_model_from_cfg

        torch.manual_seed(seed)  # both paths start from the same weights
        self.rt, self.old = rt, old
        self.model = rt.prepare(build_model_from_cfg(cfg)).train()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)
        self.store = store
        self.batcher = GraphBatcher(store, pin_memory=rt.pin_memory)
        self.forward = torch.compile(self.model) if compile_model else self.model

    def run(self, index_batches: list[np.ndarray]) -> float:
        """Train on the batches; returns the seconds taken (collate included)."""
        sync = torch.cuda.synchronize if self.rt.device.type == "cuda" else (lambda: None)
        sync()
        t0 = time.perf_counter()
        for idx in index_batches:
            batch = self.store.batch(idx) if self.old else self.batcher.batch(idx)
            batch = batch.to(self.rt.device, non_blocking=True)
            self.opt.zero_grad(set_to_none=True)
            with self.rt.autocast():
                logits = self.forward(batch)
            loss = torch.nn.functional.cross_entropy(logits.float(), batch.y)
            loss.backward()
            self.opt.step()
        sync()
        return time.perf_counter() - t0


def compare(
    name: str,
    widths: list[int],
    device: torch.device,
    precision: str = "bf16",
    batch_size: int = 64,
    nodes_per_graph: int = 3,
    batches: int = 4,
    rounds: int = 5,
    seed: int = 0,
    compile_model: bool = False,
    map_size: int | None = None,
) -> dict[str, Any]:
    """The old, layout and new training paths of model ``name`` at ``widths``, alternated
    ``rounds`` times on the same ``batches`` batches; graphs/s of each, the ratios new /
    layout and layout / old, the peak RSS.
    """
    from giwt.models.build import model_cfg

    overrides: dict[str, Any] = {"encoder_channels": list(widths)}
    if map_size is not None:
        overrides["map_size"] = map_size
    cfg = model_cfg(name, **overrides)
    store = synthetic_store(
        batch_size * batches, nodes_per_graph, int(cfg["map_size"]), graph_r_fov(cfg), seed
    )
    rng = np.random.default_rng(seed)
    index_batches = [rng.permutation(len(store))[:batch_size] for _ in range(batches)]
    prec, why = resolve_precision(precision, device)
    paths = {
        "old": _Path(name, cfg, store, Runtime(device, "fp32", False, "old", False), True, seed),
        "layout": _Path(name, cfg, store, Runtime(device, prec, True, why, False), False, seed),
        "new": _Path(
            name, cfg, store, Runtime(device, prec, True, why, True), False, seed, compile_model
        ),
    }
    for path in paths.values():  # warm-up: allocator, kernels (and the compile)
        path.run(index_batches[:1])
    times: dict[str, list[float]] = {k: [] for k in paths}
    for _ in range(rounds):
        for key, path in paths.items():
            times[key].append(path.run(index_batches))
    graphs = batch_size * batches

    def ratio(slow: str, fast: str) -> float:
        return statistics.median(a / b for a, b in zip(times[slow], times[fast], strict=True))

    return {
        "model": name,
        "widths": list(widths),
        "device": device.type,
        "precision": prec,
        **{f"{k}_graphs_per_s": graphs / min(t) for k, t in times.items()},
        "ratio": ratio("layout", "new"),
        "layout_ratio": ratio("old", "layout"),
        "peak_rss_mb": peak_rss_mb(),
        "batch_size": batch_size,
        "nodes_per_graph": nodes_per_graph,
        "threads": torch.get_num_threads(),
        "compile": compile_model,
    }


def benchmark_throughput(
    name: str,
    n_graphs: int = 256,
    batch_size: int = 64,
    nodes_per_graph: int = 3,
    seed: int = 0,
    **overrides: Any,
) -> dict[str, Any]:
    """Training throughput of model ``name`` on the CPU along the old path (fp32,
    contiguous, eager): graphs/s of forward, backward and Adam step on random batches
    (one warm-up batch not counted).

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
    from giwt.models.build import model_cfg

    tune_cpu_allocator()
    cfg = model_cfg(name, **overrides)
    n_batches = max(1, math.ceil(n_graphs / batch_size))
    store = synthetic_store(
        batch_size * (n_batches + 1), nodes_per_graph, int(cfg["map_size"]), graph_r_fov(cfg), seed
    )
    idx = np.arange(len(store)).reshape(n_batches + 1, batch_size)
    path = _Path(
        name, cfg, store, Runtime(torch.device("cpu"), "fp32", False, "old path"), True, seed
    )
    path.run([idx[0]])
    seconds = path.run(list(idx[1:]))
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
        "encoder_channels": list(path.model.encoder.channels),
        "parameters": sum(p.numel() for p in path.model.parameters()),
    }


def profile_widths() -> dict[str, list[int]]:
    """Encoder widths of the ``quick`` profile and of the default model (read from ``conf/``)."""
    from omegaconf import OmegaConf

    from giwt.config import CONF_DIR, compose_cfg

    shared = OmegaConf.load(Path(CONF_DIR) / "model" / "shared" / "turnnet.yaml")
    return {
        "quick": list(compose_cfg(["profile=quick"]).model.encoder_channels),
        "default": list(shared.encoder_channels),  # the models' own, before a profile's override
    }


def bench_train(
    cfg,
    seed: int = 0,
    device: str = "cpu",
    models: tuple[str, ...] = MODELS,
    rounds: int = 5,
    compile_model: bool = False,
    threads: int | None = None,
    printer=print,
) -> dict:
    """The old, layout and new training paths of every model at the quick and default widths."""
    dev = pick_device(device)
    if dev.type == "cpu":
        torch.set_num_threads(int(cfg.trainer.threads) if threads is None else threads)
        tune_cpu_allocator()
    from giwt.report.summary import machine
    from giwt.train.loop import batch_size_for

    bs = batch_size_for(cfg, dev)
    host = machine()
    out: dict[str, Any] = {"machine": host}
    flags = ", ".join(k for k in ("avx512", "amx") if host[k]) or "no AVX-512, no AMX"
    printer(
        f"{'model':6} {'profile':7} {'widths':12} {'old g/s':>9} {'layout g/s':>10} {'new g/s':>9} "
        f"{'new/layout':>10} {'layout/old':>10} {'peak RSS MB':>11}  ({dev.type}, "
        f"{torch.get_num_threads()} thread(s), batch {bs}, {host['cpu']}: {flags})"
    )
    for profile, widths in profile_widths().items():
        for name in models:
            r = compare(
                name,
                widths,
                dev,
                str(cfg.trainer.precision),
                batch_size=bs,
                rounds=rounds,
                seed=seed,
                compile_model=compile_model,
            )
            r["profile"] = profile
            out[f"{name}_{profile}"] = r
            printer(
                f"{name:6} {profile:7} {str(widths):12} {r['old_graphs_per_s']:9.1f} "
                f"{r['layout_graphs_per_s']:10.1f} {r['new_graphs_per_s']:9.1f} "
                f"{r['ratio']:10.2f} {r['layout_ratio']:10.2f} {r['peak_rss_mb']:11.0f}"
                f"  {r['precision']}"
            )
    return out


def add_arguments(parser) -> None:
    """The train benchmark's own options on its ``python -m giwt.bench train`` subcommand."""
    parser.add_argument(
        "--device", default="cpu", choices=["cpu", "cuda"], help="where it runs (cuda: needs a GPU)"
    )
    parser.add_argument("--rounds", type=int, default=5, help="alternations of the paths")
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--compile", action="store_true", help="torch.compile the new path")


def run(
    cfg,
    seed: int = 0,
    device: str = "cpu",
    rounds: int = 5,
    models: list[str] | tuple[str, ...] = MODELS,
    compile: bool = False,
) -> dict:
    """Registry entry of :data:`giwt.bench.BENCHES`: :func:`bench_train` with CLI options."""
    return bench_train(
        cfg, seed=seed, device=device, models=tuple(models), rounds=rounds, compile_model=compile
    )


#: graphs per (scene, snapshot) of an expert dataset, measured on the quick ds4 dataset
#: (1201 graphs from 60 scenes x 8 snapshots); sizes the paper-profile projection.
GRAPHS_PER_SNAPSHOT = 2.5


def paper_jobs(cfg) -> list[dict[str, Any]]:
    """The training jobs of a profile (Table I, the task pools, the FOV sweep), each with
    its train/eval graph counts, epochs (the max: early stopping only shortens) and its
    map-size cost factor relative to ``sensor.map_size``.
    """
    d = cfg.data
    per_dataset = d.scenes * d.snapshots_per_scene * GRAPHS_PER_SNAPSHOT
    train_share = d.splits[0] / sum(d.splits)
    jobs = []
    for _ in range(len(d.catalog) * len(cfg.report.models) * len(cfg.trainer.seeds)):
        jobs.append(
            {"kind": "table1", "datasets": 1, "epochs": cfg.trainer.max_epochs, "cost": 1.0}
        )
    for pool in d.pools.values():
        for _ in range(len(cfg.report.models)):
            jobs.append(
                {
                    "kind": "pool",
                    "datasets": len(pool),
                    "epochs": cfg.trainer.max_epochs,
                    "cost": 1.0,
                }
            )
    for r in cfg.fov.radii:
        side = 2 * r / cfg.world.resolution + 1  # local map cells per side at radius r
        for _ in range(len(cfg.fov.datasets) * len(cfg.fov.models) * len(cfg.fov.seeds)):
            jobs.append(
                {
                    "kind": "fov",
                    "datasets": 1,
                    "epochs": cfg.fov.max_epochs,
                    "cost": (side / cfg.sensor.map_size) ** 2,
                }
            )
    for job in jobs:
        n = per_dataset * job.pop("datasets")
        job["train_graphs"], job["eval_graphs"] = n * train_share, n * (1 - train_share)
    return jobs


def gpu_check(epochs: int = 3, seed: int = 0, printer=print) -> dict[str, Any]:
    """Train one paper-size GIWT run (paper widths, ``trainer.cuda_batch_size``, bf16,
    channels-last, pinned batches) for ``epochs`` epochs on CUDA; print graphs/s and the
    projected wall time of every training job of the ``paper`` profile.

    Raises:
        ConfigError: no CUDA device (``trainer.device=cuda`` is refused).
    """
    from giwt.config import compose_cfg
    from giwt.models import build_model_from_cfg
    from giwt.train.loop import batch_size_for, evaluate, train_epoch
    from giwt.train.runtime import resolve_runtime

    cfg = compose_cfg(
        ["profile=paper", "model=giwt", "trainer.device=cuda", "logger.enabled=false"]
    )
    rt = resolve_runtime(cfg)  # ConfigError without a GPU
    bs = batch_size_for(cfg, rt.device)
    jobs = paper_jobs(cfg)
    n_train = int(jobs[0]["train_graphs"])
    n_eval = int(jobs[0]["eval_graphs"])
    m = cfg.model
    train_b = GraphBatcher(synthetic_store(n_train, 3, m.map_size, m.r_fov, seed), True)
    eval_b = GraphBatcher(synthetic_store(n_eval, 3, m.map_size, m.r_fov, seed + 1), True)
    torch.manual_seed(seed)
    model = rt.prepare(build_model_from_cfg(m))
    opt = torch.optim.Adam(model.parameters(), lr=cfg.trainer.lr)
    rng = np.random.default_rng(seed)
    times, eval_times = [], []
    for _ in range(epochs + 1):  # the first epoch warms up cuDNN autotuning and caches
        torch.cuda.synchronize()
        t0 = time.perf_counter()
        train_epoch(model, train_b, opt, bs, rt, rng)
        torch.cuda.synchronize()
        t1 = time.perf_counter()
        evaluate(model, eval_b, bs, rt.device)
        torch.cuda.synchronize()
        times.append(t1 - t0)
        eval_times.append(time.perf_counter() - t1)
    train_rate = n_train / statistics.median(times[1:])
    eval_rate = n_eval / statistics.median(eval_times[1:])
    total = sum(
        j["epochs"] * j["cost"] * (j["train_graphs"] / train_rate + j["eval_graphs"] / eval_rate)
        for j in jobs
    )
    out = {
        "device": torch.cuda.get_device_name(rt.device),
        "precision": rt.precision,
        "batch_size": bs,
        "widths": list(m.encoder_channels),
        "train_graphs": n_train,
        "train_graphs_per_s": train_rate,
        "eval_graphs_per_s": eval_rate,
        "paper_jobs": len(jobs),
        "projected_paper_train_hours": total / 3600,
        "peak_gpu_mem_gb": torch.cuda.max_memory_allocated() / 1e9,
    }
    printer(
        f"GIWT paper widths {out['widths']} on {out['device']} ({rt.precision}, batch "
        f"{bs}): {train_rate:.0f} train graphs/s, {eval_rate:.0f} eval graphs/s"
    )
    printer(
        f"projected wall time of the {len(jobs)} paper training jobs, one GPU, max "
        f"epochs (GIWT's rate for every model, an upper bound): "
        f"{out['projected_paper_train_hours']:.2f} h"
    )
    return out
