"""The PyTorch Geometric dataset of one split, pooled over one or more expert datasets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig
from torch_geometric.data import Batch, Data, Dataset

from giwt.config import KEYPOINTS, data_tag, fov_tag
from giwt.data.store import GraphStore

#: Directory under ``paths.data_dir`` of each ``data.keypoints`` mode
#: (docs/design.md#planner-key-points).
KEYPOINT_DIRS = dict(zip(KEYPOINTS, ("datasets", "planner"), strict=True))


class DatasetMismatchError(ValueError):
    """A dataset split is missing, empty, or was built with other sensing parameters."""


def dataset_dir(cfg: DictConfig, name: str, r_fov: float | None = None) -> Path:
    """Directory of dataset ``name`` built at ``r_fov`` (the config's radius by default).

    Its tag is :func:`giwt.config.data_tag` of the config's ``sensor.r_fov`` and
    ``comm.r_com`` (``r2.5``, or ``r2.5c5.0`` when the two differ); a given ``r_fov``
    names the data built with r_com = r_fov. The root is ``data.dagger_dir`` when set (a
    DAgger round, docs/design.md#dagger), else the ``data.keypoints`` mode's directory under
    ``paths.data_dir`` (docs/design.md#planner-key-points).
    """
    tag = data_tag(cfg.sensor.r_fov, cfg.comm.r_com) if r_fov is None else fov_tag(r_fov)
    d = cfg.data
    root = (
        Path(d.dagger_dir)
        if d.dagger_dir is not None
        else Path(cfg.paths.data_dir) / KEYPOINT_DIRS[d.keypoints]
    )
    return root / name / tag


def pool_stores(stores: list[GraphStore]) -> GraphStore:
    """One store of all graphs of ``stores``, in order, holding the uint8 maps once.

    A single store is used as it is (no copy). For a pool the maps are moved member by
    member into one preallocated array and each member's own array is dropped at once,
    so the peak is the pool plus one member, not twice the pool.
    """
    if len(stores) == 1:
        return stores[0].finalize()
    stores = [s.finalize() for s in stores]
    total = sum(len(s.maps) for s in stores)
    maps = np.empty((total, *stores[0].maps.shape[1:]), dtype=np.uint8)
    at = 0
    for s in stores:
        n = len(s.maps)
        maps[at : at + n] = s.maps
        s.maps = s.maps[:0]  # drop the member's copy; concat below sees no maps
        at += n
    pooled = GraphStore.concat(stores)
    pooled.maps = maps
    return pooled


class ExpertGraphDataset(Dataset):
    """Star-graph samples of one split, read from one or more store files.

    See docs/design.md#expert-datasets.

    Args:
        files: ``<split>.npz`` store files; several are pooled in order.
        expected: attributes a consumer needs (``r_fov``, ``map_size``...); a file built
            with other values is refused with a message naming both.
    """

    def __init__(self, files: list[str | Path], expected: dict | None = None):
        super().__init__()
        stores = []
        for f in files:
            store = GraphStore.load(f)
            for key, want in (expected or {}).items():
                have = store.attrs.get(key)
                if have is None or abs(float(have) - float(want)) > 1e-9:
                    raise DatasetMismatchError(
                        f"{f}: built with {key}={have}, but the model config expects {key}={want}"
                    )
            stores.append(store)
        if not stores:
            raise DatasetMismatchError("no dataset files given")
        self.store = pool_stores(stores)
        if len(self.store) == 0:  # a pooled member may be empty, the pool may not
            names = ", ".join(str(f) for f in files)
            raise DatasetMismatchError(f"{names}: the split is empty (0 graphs)")
        self.files = [Path(f) for f in files]

    def len(self) -> int:
        """Number of graphs in the pooled split (the PyG ``Dataset`` length hook)."""
        return len(self.store)

    def get(self, idx: int) -> Data:
        """Graph ``idx`` of the pooled split as a PyG ``Data`` (the PyG item hook)."""
        return self.store[idx]


def _ranges(starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """``concatenate([arange(a, a + n) for a, n in zip(starts, sizes)])`` without a loop."""
    total = int(sizes.sum())
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    return np.arange(total, dtype=np.int64) + np.repeat(starts - offsets, sizes)


class GraphBatcher:
    """Collates batches of a :class:`GraphStore` by index gathers, no Python loop per graph.

    The maps stay the store's uint8 array (one copy in memory, never floats); a batch
    gathers its nodes' maps, optionally into pinned memory for non-blocking copies to a
    GPU. The model converts them to its compute dtype once per batch.

    Args:
        store: a finalized store (arrays, not lists).
        pin_memory: gather into page-locked host memory (CUDA training).
    """

    def __init__(self, store: GraphStore, pin_memory: bool = False) -> None:
        store.finalize()
        self.store = store
        self.pin_memory = pin_memory
        self.maps = torch.from_numpy(np.ascontiguousarray(store.maps))  # shares memory
        self.node_ptr = np.asarray(store.node_ptr, dtype=np.int64)
        self.cell = torch.from_numpy(np.asarray(store.cell, dtype=np.int64))
        self.dist = torch.from_numpy(np.ascontiguousarray(store.dist))
        self.bearing = torch.from_numpy(np.ascontiguousarray(store.bearing))
        self.y = torch.from_numpy(np.asarray(store.meta["y"], dtype=np.int64))

    def __len__(self) -> int:
        return len(self.node_ptr) - 1

    def _gather_maps(self, nodes: torch.Tensor) -> torch.Tensor:
        if not self.pin_memory:
            return self.maps.index_select(0, nodes)
        out = torch.empty(
            (len(nodes), *self.maps.shape[1:]), dtype=self.maps.dtype, pin_memory=True
        )
        return torch.index_select(self.maps, 0, nodes, out=out)

    def batch(self, graphs: np.ndarray) -> Batch:
        """The PyG ``Batch`` of ``graphs`` (same content and order as ``store.batch``)."""
        graphs = np.asarray(graphs, dtype=np.int64)
        starts = self.node_ptr[graphs]
        sizes = self.node_ptr[graphs + 1] - starts
        nodes = _ranges(starts, sizes)
        edges = _ranges(starts - graphs, sizes - 1)  # a graph of n nodes has n - 1 edges
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        batch_vec = np.repeat(np.arange(len(graphs), dtype=np.int64), sizes)
        # edges j -> 0 of each graph: the sources are the non-root nodes, targets their root
        is_root = np.zeros(len(nodes), dtype=bool)
        is_root[ptr[:-1]] = True
        src = np.flatnonzero(~is_root)
        dst = ptr[:-1][batch_vec[src]]
        nodes_t, edges_t = torch.from_numpy(nodes), torch.from_numpy(edges)
        out = Batch(
            x=self._gather_maps(nodes_t),
            edge_index=torch.from_numpy(np.stack([src, dst])),
            dist=self.dist.index_select(0, edges_t),
            bearing=self.bearing.index_select(0, edges_t),
            cell=self.cell.index_select(0, nodes_t),
            y=self.y.index_select(0, torch.from_numpy(graphs)),
            batch=torch.from_numpy(batch_vec),
            ptr=torch.from_numpy(ptr),
        )
        out._num_graphs = len(graphs)
        return out


def load_split(cfg: DictConfig, split: str, expected: dict | None = None) -> ExpertGraphDataset:
    """The ``split`` (train/test/val) of the pooled datasets ``cfg.data.datasets``."""
    if split not in ("train", "test", "val"):
        raise ValueError(f"split={split!r}: must be train, test or val")
    files = [dataset_dir(cfg, name) / f"{split}.npz" for name in cfg.data.datasets]
    missing = [str(f) for f in files if not f.exists()]
    if missing:
        raise DatasetMismatchError(
            f"dataset split missing: {', '.join(missing)} (build it with `snakemake -j2 datasets`)"
        )
    return ExpertGraphDataset(files, expected)
