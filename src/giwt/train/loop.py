"""Training of one model on one (pooled) dataset: cross-entropy, Adam, early stopping on
validation accuracy, the best checkpoint kept, test accuracy reported (docs/design.md#models).
"""

from __future__ import annotations

import copy
import logging
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from giwt.config import reads, seed_everything
from giwt.data.dataset import DatasetMismatchError, GraphBatcher, load_split
from giwt.data.store import GraphStore
from giwt.tracking import mlflow_run
from giwt.train.allocator import release_cpu_memory, tune_cpu_allocator
from giwt.train.checkpoint import save_checkpoint
from giwt.train.predictions import FILE_NAME as PREDICTIONS_FILE
from giwt.train.predictions import test_predictions, write_predictions
from giwt.train.runtime import Runtime, resolve_runtime
from giwt.train.tracking import cell_tags, log_split_inputs, run_reference
from giwt.utils import atomic_path, write_json, write_text

log = logging.getLogger(__name__)


def batch_bounds(n: int, batch_size: int, merge_short: bool = False) -> list[tuple[int, int]]:
    """(start, stop) of each batch of ``n`` items; with ``merge_short``, a last batch of fewer
    than half ``batch_size`` items joins the one before it (a step on a few graphs is noise).
    """
    bounds = [(start, min(start + batch_size, n)) for start in range(0, n, batch_size)]
    if merge_short and len(bounds) > 1 and bounds[-1][1] - bounds[-1][0] < batch_size / 2:
        bounds[-2:] = [(bounds[-2][0], n)]
    return bounds


def node_target(sizes: np.ndarray, batch_size: int) -> int:
    """Nodes a batch of :func:`node_batches` holds: ``batch_size`` times the mean nodes per
    graph, at least the largest graph.
    """
    sizes = np.asarray(sizes)
    return max(int(round(batch_size * float(sizes.mean()))), int(sizes.max())) if len(sizes) else 1


def node_batches(
    sizes: np.ndarray,
    batch_size: int,
    rng: np.random.Generator | None = None,
    target: int | None = None,
) -> list[np.ndarray]:
    """Graph indices of one epoch in batches of a fixed node count.

    The target is :func:`node_target` unless given (evaluation passes use the training
    split's, so every encoder call of a job has one size). Graphs are taken in a random
    order (``rng``; store order without it) while they fit; the rest of a batch is filled
    with the earliest graph of the largest size that still fits. Every batch but the last
    few then has the same node count, so the encoder's activation buffers keep one size
    from step to step and the kept heap is reused instead of fragmenting. Every
    graph appears once. A last batch of fewer than half the target nodes and the one before
    it are cut into two halves by node count (each at least a quarter of the target), so no
    batch is a few graphs and none is larger than the target, which would need a
    larger buffer than any before it.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    n = len(sizes)
    order = rng.permutation(n) if rng is not None else np.arange(n)
    if n == 0:
        return []
    target = max(int(target or node_target(sizes, batch_size)), int(sizes.max()))
    by_size = {int(s): deque(int(g) for g in order if sizes[g] == s) for s in np.unique(sizes)}
    used = np.zeros(n, dtype=bool)
    batches: list[list[int]] = []
    pos, left = 0, n

    def take(g: int, batch: list[int]) -> int:
        used[g] = True
        batch.append(g)
        return int(sizes[g])

    while left:
        batch, total = [], 0
        while pos < n and (used[order[pos]] or total + sizes[order[pos]] <= target):
            if not used[order[pos]]:
                total += take(int(order[pos]), batch)
            pos += 1
        while total < target:  # fill the rest: the largest size that fits, earliest first
            fits = None
            for s in sorted(by_size, reverse=True):
                q = by_size[s]
                while q and used[q[0]]:
                    q.popleft()
                if q and s <= target - total:
                    fits = q
                    break
            if fits is None:
                break
            total += take(fits.popleft(), batch)
        left -= len(batch)
        batches.append(batch)
    if len(batches) > 1 and int(sizes[batches[-1]].sum()) < target / 2:
        batches[-2:] = _halves(batches[-2] + batches[-1], sizes)
    return [np.asarray(b, dtype=np.int64) for b in batches]


def _halves(graphs: list[int], sizes: np.ndarray) -> list[list[int]]:
    """``graphs`` in order, cut where the first part first holds half of their nodes."""
    cum = np.cumsum(sizes[graphs])
    cut = int(np.searchsorted(cum, cum[-1] / 2)) + 1
    return [graphs[:cut], graphs[cut:]] if cut < len(graphs) else [graphs]


def batch_indices(
    batcher: GraphBatcher,
    batch_size: int,
    rng: np.random.Generator | None = None,
    batching: str = "graphs",
    target: int | None = None,
) -> list[np.ndarray]:
    """Graph indices of each batch of one pass: shuffled when ``rng`` is given (training),
    else in store order; a short last batch is merged (graphs, training only) or halved with
    the one before (nodes, every pass). ``batching="nodes"`` gives
    batches of a fixed node count (:func:`node_batches`, ``target`` nodes when given),
    ``"graphs"`` batches of ``batch_size`` graphs.
    """
    if batching == "nodes":
        return node_batches(np.diff(batcher.store.node_ptr), batch_size, rng, target)
    order = rng.permutation(len(batcher)) if rng is not None else np.arange(len(batcher))
    return [order[a:b] for a, b in batch_bounds(len(order), batch_size, rng is not None)]


def iterate(
    batcher: GraphBatcher,
    batch_size: int,
    rng: np.random.Generator | None = None,
    batching: str = "graphs",
    target: int | None = None,
):
    """Yield the batches of :func:`batch_indices`."""
    for graphs in batch_indices(batcher, batch_size, rng, batching, target):
        yield batcher.batch(graphs)


def _as_batcher(store: GraphStore | GraphBatcher, device: torch.device) -> GraphBatcher:
    if isinstance(store, GraphBatcher):
        return store
    return GraphBatcher(store, pin_memory=device.type == "cuda")


@torch.no_grad()
def evaluate(
    model: torch.nn.Module,
    store: GraphStore | GraphBatcher,
    batch_size: int,
    device: torch.device,
    batching: str = "graphs",
    target: int | None = None,
) -> dict[str, Any]:
    """Loss, accuracy, the 2 x 2 confusion matrix (rows true, cols predicted) and every
    graph's predicted label in store order, in fp32 (batches as :func:`batch_indices`).
    """
    model.eval()
    batcher = _as_batcher(store, device)
    loss, correct, cm = 0.0, 0, np.zeros((2, 2), dtype=np.int64)
    predicted = np.zeros(len(batcher), dtype=np.int64)
    with torch.autocast(device.type, enabled=False):  # evaluation stays fp32
        for graphs in batch_indices(batcher, batch_size, None, batching, target):
            batch = batcher.batch(graphs).to(device, non_blocking=True)
            logits = model(batch).float()
            loss += float(torch.nn.functional.cross_entropy(logits, batch.y, reduction="sum"))
            pred = logits.argmax(1)
            correct += int((pred == batch.y).sum())
            np.add.at(cm, (batch.y.cpu().numpy(), pred.cpu().numpy()), 1)
            predicted[graphs] = pred.cpu().numpy()
    n = max(len(batcher), 1)
    return {"loss": loss / n, "acc": correct / n, "confusion": cm.tolist(), "predicted": predicted}


def train_step(
    model: torch.nn.Module, opt: torch.optim.Optimizer, batch, rt: Runtime
) -> tuple[torch.Tensor, torch.Tensor]:
    """One forward (autocast in ``rt.precision``), fp32 loss, backward and Adam step;
    returns the detached loss and logits.
    """
    opt.zero_grad(set_to_none=True)
    with rt.autocast():
        logits = model(batch)
    loss = torch.nn.functional.cross_entropy(logits.float(), batch.y)
    loss.backward()
    opt.step()
    return loss.detach(), logits.detach()


def train_epoch(
    model: torch.nn.Module,
    batcher: GraphBatcher,
    opt: torch.optim.Optimizer,
    batch_size: int,
    rt: Runtime,
    rng: np.random.Generator | None,
    batching: str = "graphs",
    target: int | None = None,
) -> dict[str, float]:
    """One training pass over ``batcher``, a step a batch; the epoch's mean loss and accuracy."""
    model.train()
    loss_sum = torch.zeros((), dtype=torch.float64, device=rt.device)
    correct = torch.zeros((), dtype=torch.int64, device=rt.device)
    for batch in iterate(batcher, batch_size, rng, batching, target):
        batch = batch.to(rt.device, non_blocking=True)
        loss, logits = train_step(model, opt, batch, rt)
        loss_sum += loss.double() * batch.num_graphs  # summed on the device: no sync a step
        correct += (logits.argmax(1) == batch.y).sum()
    return {"loss": float(loss_sum) / len(batcher), "acc": int(correct) / len(batcher)}


def _file_stamps(files: list[Path]) -> dict[str, tuple[int, int]]:
    """Size and modification time (ns) of each file: what tells a replaced file."""
    return {str(f): (st.st_size, st.st_mtime_ns) for f in files for st in (f.stat(),)}


def _check_test_split(cfg: DictConfig, expected: dict) -> dict[str, tuple[int, int]]:
    """Read and check the test split at start-up, let it go, and return its files' stamps."""
    return _file_stamps(load_split(cfg, "test", expected).files)


def _reload_test_split(
    cfg: DictConfig, expected: dict, stamps: dict[str, tuple[int, int]], pin_memory: bool
) -> GraphBatcher:
    """The test split, read again for the test pass; it must be the one checked at start-up."""
    split = load_split(cfg, "test", expected)
    changed = [f for f, stamp in _file_stamps(split.files).items() if stamps.get(f) != stamp]
    if changed:
        raise DatasetMismatchError(
            f"{', '.join(changed)}: the test split changed during "
            "training (size or modification time), refused"
        )
    return GraphBatcher(split.store, pin_memory)


def batch_size_for(cfg: DictConfig, device: torch.device) -> int:
    """``data.batch_size``, or ``trainer.cuda_batch_size`` (when set) on a GPU."""
    cuda_bs = cfg.trainer.cuda_batch_size
    if device.type == "cuda" and cuda_bs is not None:
        return int(cuda_bs)
    return int(cfg.data.batch_size)


def _confusion_figure(cm, path: Path, title: str) -> None:
    """The 2 x 2 confusion matrix as a small PNG (rows expert, columns predicted), drawn
    with Pillow: matplotlib's import alone would cost a training job about 2.5 s.
    """
    from PIL import Image, ImageDraw, ImageFont

    cm = np.asarray(cm, dtype=np.int64)
    cell, left, top = 110, 80, 50
    img = Image.new("RGB", (left + 2 * cell + 20, top + 2 * cell + 60), "white")
    draw = ImageDraw.Draw(img)
    font, small = ImageFont.load_default(size=18), ImageFont.load_default(size=13)
    draw.text((img.width / 2, 20), title, fill="black", font=small, anchor="mm")
    peak = max(int(cm.max()), 1)
    light, dark = np.array([247, 251, 255]), np.array([8, 48, 107])  # matplotlib's Blues ends
    for (i, j), v in np.ndenumerate(cm):
        share = v / peak
        colour = tuple(int(c) for c in np.round(light + share * (dark - light)))
        x0, y0 = left + j * cell, top + i * cell
        draw.rectangle([x0, y0, x0 + cell - 1, y0 + cell - 1], fill=colour, outline="grey")
        draw.text(
            (x0 + cell / 2, y0 + cell / 2),
            str(int(v)),
            font=font,
            anchor="mm",
            fill="white" if share > 0.5 else "black",
        )
    for k, name in enumerate(("left", "right")):
        draw.text(
            (left + k * cell + cell / 2, top + 2 * cell + 14),
            name,
            fill="black",
            font=small,
            anchor="mm",
        )
        draw.text(
            (left - 8, top + k * cell + cell / 2), name, fill="black", font=small, anchor="rm"
        )
    draw.text(
        (left + cell, top + 2 * cell + 40), "predicted", fill="black", font=small, anchor="mm"
    )
    draw.text((10, top - 20), "expert", fill="black", font=small, anchor="lm")
    with atomic_path(path) as tmp:
        img.save(tmp, format="PNG")


# the model, the optimiser, the loader batch size and the runtime (precision, layout, device)
@reads(
    "model",
    "trainer.max_epochs",
    "trainer.patience",
    "trainer.lr",
    "trainer.weight_decay",
    "trainer.precision",
    "trainer.channels_last",
    "trainer.lookup_stem",
    "trainer.cuda_batch_size",
    "trainer.device",
    "trainer.threads",
    "trainer.batching",
    "data.batch_size",
)
def train(
    cfg: DictConfig, run_dir: str | Path, group: str | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Train ``cfg.model`` on ``cfg.data.datasets``; returns (metrics, objects).

    Writes ``checkpoint.pt``, ``metrics.json``, ``config.yaml`` and ``confusion.png``
    into ``run_dir`` and, when ``logger.enabled``, an MLflow run in the train experiment.
    """
    from giwt.model_options import VARIANT_KEYS, resolve_variant
    from giwt.models import build_model_from_cfg

    t0 = time.perf_counter()
    run_dir = Path(run_dir)
    rt = resolve_runtime(cfg)  # bad device/precision fail here, before the data is read
    device = rt.device
    if device.type == "cpu":
        torch.set_num_threads(int(cfg.trainer.threads))
    seed_everything(int(cfg.seed))
    # model=giwt_best: the ablation's choice, so the checkpoint holds concrete options
    model_cfg = resolve_variant(OmegaConf.to_container(cfg.model, resolve=True))
    expected = {
        "r_fov": cfg.model.get("r_fov", cfg.sensor.r_fov),
        "r_com": cfg.comm.r_com,
        "map_size": cfg.model.map_size,
    }
    # splits by map (docs/design.md#splits-by-map); every split must exist, be non-empty and
    # match the model config. The test split is checked here and read again after training,
    # so that its maps are not resident beside the training activations (the training memory
    # bound)
    splits = {
        name: GraphBatcher(load_split(cfg, name, expected).store, rt.pin_memory)
        for name in ("train", "val")
    }
    test_stamps = _check_test_split(cfg, expected)
    if device.type == "cpu":  # after the data, which keep their own mappings outside the heap
        tune_cpu_allocator()
    model = rt.prepare(build_model_from_cfg(model_cfg))
    opt = torch.optim.Adam(
        model.parameters(), lr=cfg.trainer.lr, weight_decay=cfg.trainer.weight_decay
    )
    rng = np.random.default_rng(int(cfg.seed))
    bs = batch_size_for(cfg, device)
    batching = str(cfg.trainer.batching)  # nodes: every pass at the training split's node count
    target = node_target(np.diff(splits["train"].store.node_ptr), bs)
    tags = {
        "dataset": cfg.data.name,
        "model": cfg.model.name,
        "seed": int(cfg.seed),
        "group": group or "single",
    }
    run_name = f"{cfg.data.name}-{cfg.model.name}-seed{cfg.seed}"
    history, best, best_state, best_epoch, stale = [], -1.0, None, -1, 0
    stage = str(cfg.trainer.experiment)
    tags["r_fov"] = float(cfg.sensor.r_fov)
    tags.update(cell_tags(cfg))  # seeds of one Table I cell share `cell` (UI Group by)
    with mlflow_run(cfg, stage, run_name, params=cfg, tags=tags) as mlflow:
        if mlflow is not None:
            log_split_inputs(mlflow, cfg)
        for epoch in range(int(cfg.trainer.max_epochs)):
            tr = train_epoch(model, splits["train"], opt, bs, rt, rng, batching, target)
            va = evaluate(model, splits["val"], bs, device, batching, target)
            if device.type == "cpu":  # pages the pass touched beside training's buffers
                release_cpu_memory()
            row = {
                "epoch": epoch,
                "train_loss": tr["loss"],
                "train_acc": tr["acc"],
                "val_loss": va["loss"],
                "val_acc": va["acc"],
            }
            history.append(row)
            log.info("%s epoch %d: %s", run_name, epoch, row)
            if mlflow is not None:
                mlflow.log_metrics({k: v for k, v in row.items() if k != "epoch"}, step=epoch)
            if va["acc"] > best:
                best, best_epoch, stale = va["acc"], epoch, 0
                best_state = copy.deepcopy(model.state_dict())
            else:
                stale += 1
                if stale >= int(cfg.trainer.patience):
                    break
        model.load_state_dict(best_state)
        split_graphs = {f"{name}_graphs": len(split) for name, split in splits.items()}
        data_attrs = splits["train"].store.attrs
        splits.clear()  # training's maps are done with; the test pass runs on its own
        if device.type == "cpu":
            release_cpu_memory()  # the kept activation buffers would only add to peak RSS
        test = _reload_test_split(cfg, expected, test_stamps, rt.pin_memory)
        te = evaluate(model, test, bs, device, batching, target)
        metrics = {
            "test_acc": te["acc"],
            "test_loss": te["loss"],
            "val_acc": best,
            "best_epoch": best_epoch,
            "epochs": len(history),
            **split_graphs,
            "test_graphs": len(test),
            "confusion": te["confusion"],
            "dataset": cfg.data.name,
            "model": cfg.model.name,
            "seed": int(cfg.seed),
            "variant": {k: model_cfg[k] for k in VARIANT_KEYS if k in model_cfg},
            "r_fov": float(cfg.sensor.r_fov),
            "r_com": float(cfg.comm.r_com),
            "seconds": time.perf_counter() - t0,
            **rt.describe(),
            "batch_size": bs,
            "history": history,
        }
        meta = {k: metrics[k] for k in ("dataset", "seed", "test_acc", "val_acc", "best_epoch")}
        meta["data_attrs"] = data_attrs
        run_dir.mkdir(parents=True, exist_ok=True)
        save_checkpoint(run_dir / "checkpoint.pt", model, model_cfg, meta)
        write_predictions(
            run_dir / PREDICTIONS_FILE,  # per-graph, for the bootstraps
            test_predictions(te["predicted"], test.store),
        )
        write_text(run_dir / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
        _confusion_figure(
            te["confusion"], run_dir / "confusion.png", f"{run_name} test acc {te['acc']:.3f}"
        )
        if mlflow is not None:
            mlflow.log_metrics(
                {
                    "test_acc": te["acc"],
                    "test_loss": te["loss"],
                    "best_val_acc": best,
                    "train_seconds": metrics["seconds"],
                }
            )
            for name in ("checkpoint.pt", "config.yaml", "confusion.png"):
                mlflow.log_artifact(str(run_dir / name))
            metrics.update(run_reference(mlflow))
        write_json(run_dir / "metrics.json", metrics)  # last: marks the run complete
    return metrics, {"model": model, "run_dir": run_dir}


def seed_dir(run_root: str | Path, seed: int) -> Path:
    """The run directory of one seed under a cell's root: ``<root>/seed<k>``."""
    return Path(run_root) / f"seed{int(seed)}"


def train_seeds(
    cfg: DictConfig, run_root: str | Path, group: str | None = None
) -> list[dict[str, Any]]:
    """Train ``cfg.model`` once per seed of ``trainer.seeds`` in this process, each into
    :func:`seed_dir`; returns each seed's metrics.

    One process trains a cell's seeds, so its imports and start-up are paid once. Each
    seed is :func:`train` with ``seed`` set: its own initialisation, batch order, early
    stopping, checkpoint, metrics and MLflow run, the same as a process of its own.
    """
    out = []
    for seed in (int(s) for s in cfg.trainer.seeds):
        seed_cfg = cfg.copy()
        with open_dict(seed_cfg):
            seed_cfg.seed = seed
        metrics, _ = train(seed_cfg, seed_dir(run_root, seed), group=group)
        out.append(metrics)
    return out
