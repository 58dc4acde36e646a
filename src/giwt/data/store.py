"""Compact columnar storage of many star graphs in one ``.npz`` file.

See docs/design.md#expert-datasets.

Maps are uint8; per-node, per-edge and per-graph arrays are concatenated with a node
pointer, so a split of thousands of graphs loads as a handful of arrays. ``np.savez``
writes fixed zip timestamps, so the same content gives byte-identical files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from giwt.utils import atomic_path

if TYPE_CHECKING:  # torch and PyG load when a graph is rebuilt: merging shards needs neither
    from torch_geometric.data import Batch, Data

GRAPH_FIELDS = {  # per-graph metadata: name -> dtype
    "y": np.int64,  # 0 = left, 1 = right
    "path_length": np.float32,  # [m] expert shortest path
    "scene_seed": np.int64,
    "scene_index": np.int64,
    "snapshot": np.int64,
    "robot": np.int64,
    "pos": np.float32,  # (G, 2) [m] deciding robot
    "goal": np.float32,  # (G, 2) [m]
}
ATTRS = ("r_fov", "map_size", "resolution", "beams")


@dataclass
class GraphStore:
    """Many graphs in concatenated arrays; ``store[g]`` rebuilds graph g as a PyG ``Data``."""

    attrs: dict = field(default_factory=dict)
    maps: list | np.ndarray = field(default_factory=list)
    cell: list | np.ndarray = field(default_factory=list)
    robot_ids: list | np.ndarray = field(default_factory=list)
    dist: list | np.ndarray = field(default_factory=list)
    bearing: list | np.ndarray = field(default_factory=list)
    node_ptr: list | np.ndarray = field(default_factory=lambda: [0])
    meta: dict = field(default_factory=lambda: {k: [] for k in GRAPH_FIELDS})

    # ---------------------------------------------------------------- building
    def append(self, data: Data, **meta) -> None:
        """Add one graph (from :func:`giwt.data.build_graph`) and its metadata."""
        self.maps.append(data.x.numpy())
        self.cell.append(data.cell.numpy().astype(np.int8))
        self.robot_ids.append(data.robot_ids.numpy().astype(np.int16))
        self.dist.append(data.dist.numpy())
        self.bearing.append(data.bearing.numpy())
        self.node_ptr.append(self.node_ptr[-1] + data.num_nodes)
        for key in GRAPH_FIELDS:
            self.meta[key].append(meta[key])

    def finalize(self) -> GraphStore:
        """Concatenate the appended pieces into arrays (idempotent)."""
        s = int(self.attrs.get("map_size", 101))

        def cat(parts, dtype, shape=()):
            if isinstance(parts, np.ndarray):
                return parts
            return np.concatenate(parts).astype(dtype) if parts else np.zeros((0, *shape), dtype)

        self.maps = cat(self.maps, np.uint8, (2, s, s))
        self.cell = cat(self.cell, np.int8)
        self.robot_ids = cat(self.robot_ids, np.int16)
        self.dist = cat(self.dist, np.float32)
        self.bearing = cat(self.bearing, np.float32)
        self.node_ptr = np.asarray(self.node_ptr, dtype=np.int64)
        for key, dtype in GRAPH_FIELDS.items():
            v = self.meta[key]
            if not isinstance(v, np.ndarray):
                shape = (0, 2) if key in ("pos", "goal") else (0,)
                self.meta[key] = np.asarray(v, dtype=dtype) if len(v) else np.zeros(shape, dtype)
        return self

    # ---------------------------------------------------------------- access
    def __len__(self) -> int:
        return len(self.node_ptr) - 1

    def __getitem__(self, g: int) -> Data:
        import torch
        from torch_geometric.data import Data

        a, b = int(self.node_ptr[g]), int(self.node_ptr[g + 1])
        ea, eb = a - g, b - g - 1
        n = b - a
        return Data(
            x=torch.from_numpy(self.maps[a:b]),
            edge_index=torch.stack([torch.arange(1, n), torch.zeros(n - 1, dtype=torch.long)]),
            dist=torch.from_numpy(self.dist[ea:eb]),
            bearing=torch.from_numpy(self.bearing[ea:eb]),
            cell=torch.from_numpy(self.cell[a:b].astype(np.int64)),
            y=torch.tensor([int(self.meta["y"][g])]),
            scene_id=torch.tensor([int(self.meta["scene_seed"][g])]),
            robot=torch.tensor([int(self.meta["robot"][g])]),
            num_nodes=n,
        )

    def batch(self, graphs: np.ndarray) -> Batch:
        """Collate graphs straight from the columns into a PyG ``Batch`` (no per-graph
        ``Data`` objects: the fast path of training and evaluation).
        """
        import torch
        from torch_geometric.data import Batch

        graphs = np.asarray(graphs, dtype=np.int64)
        starts, ends = self.node_ptr[graphs], self.node_ptr[graphs + 1]
        sizes = ends - starts
        nodes = np.concatenate([np.arange(a, b) for a, b in zip(starts, ends, strict=True)])
        edges = np.concatenate(
            [np.arange(a - g, b - g - 1) for a, b, g in zip(starts, ends, graphs, strict=True)]
        )
        ptr = np.concatenate([[0], np.cumsum(sizes)])
        batch_vec = np.repeat(np.arange(len(graphs)), sizes)
        # edges j -> 0 of each graph: sources are the non-root nodes, targets their root
        is_root = np.zeros(len(nodes), dtype=bool)
        is_root[ptr[:-1]] = True
        src = np.flatnonzero(~is_root)
        dst = ptr[:-1][batch_vec[src]]
        out = Batch(
            x=torch.from_numpy(self.maps[nodes]),
            edge_index=torch.from_numpy(np.stack([src, dst]).astype(np.int64)),
            dist=torch.from_numpy(self.dist[edges]),
            bearing=torch.from_numpy(self.bearing[edges]),
            cell=torch.from_numpy(self.cell[nodes].astype(np.int64)),
            y=torch.from_numpy(np.asarray(self.meta["y"])[graphs].astype(np.int64)),
            batch=torch.from_numpy(batch_vec),
            ptr=torch.from_numpy(ptr.astype(np.int64)),
        )
        out._num_graphs = len(graphs)
        return out

    def select(self, graphs: np.ndarray) -> GraphStore:
        """A new store holding the given graph indices, in that order."""
        self.finalize()
        graphs = np.asarray(graphs, dtype=np.int64)
        out = GraphStore(attrs=dict(self.attrs))
        if len(graphs) == 0:
            return out.finalize()
        sizes = self.node_ptr[graphs + 1] - self.node_ptr[graphs]
        nodes = np.concatenate([np.arange(self.node_ptr[g], self.node_ptr[g + 1]) for g in graphs])
        edges = np.concatenate(
            [np.arange(self.node_ptr[g] - g, self.node_ptr[g + 1] - g - 1) for g in graphs]
        )
        out.maps, out.cell, out.robot_ids = (
            self.maps[nodes],
            self.cell[nodes],
            self.robot_ids[nodes],
        )
        out.dist, out.bearing = self.dist[edges], self.bearing[edges]
        out.node_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        out.meta = {k: v[graphs] for k, v in self.meta.items()}
        return out

    @staticmethod
    def concat(stores: list[GraphStore]) -> GraphStore:
        """Concatenate stores with equal attributes (pooled datasets)."""
        stores = [s.finalize() for s in stores]
        if not stores:
            raise ValueError("concat: no stores given")
        for s in stores[1:]:
            if s.attrs != stores[0].attrs:
                raise ValueError(
                    f"concat: stores differ in attributes {s.attrs} vs {stores[0].attrs}"
                )
        out = GraphStore(attrs=dict(stores[0].attrs))
        out.maps = np.concatenate([s.maps for s in stores])
        out.cell = np.concatenate([s.cell for s in stores])
        out.robot_ids = np.concatenate([s.robot_ids for s in stores])
        out.dist = np.concatenate([s.dist for s in stores])
        out.bearing = np.concatenate([s.bearing for s in stores])
        sizes = np.concatenate([np.diff(s.node_ptr) for s in stores])
        out.node_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        out.meta = {k: np.concatenate([s.meta[k] for s in stores]) for k in GRAPH_FIELDS}
        return out

    # ---------------------------------------------------------------- files
    def save(self, path: str | os.PathLike) -> None:
        """Write the store to ``path`` (.npz, compressed) atomically."""
        self.finalize()
        arrays = {
            "maps": self.maps,
            "cell": self.cell,
            "robot_ids": self.robot_ids,
            "dist": self.dist,
            "bearing": self.bearing,
            "node_ptr": self.node_ptr,
        }
        arrays.update({f"meta_{k}": v for k, v in self.meta.items()})
        arrays.update({f"attr_{k}": np.asarray(v) for k, v in self.attrs.items()})
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GraphStore:
        """Read a store written by :meth:`save`; errors name the file."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such dataset file")
        try:
            with np.load(path, allow_pickle=False) as z:  # data, never unpickled
                out = cls(attrs={k[5:]: z[k].item() for k in z.files if k.startswith("attr_")})
                out.maps, out.cell, out.robot_ids = z["maps"], z["cell"], z["robot_ids"]
                out.dist, out.bearing, out.node_ptr = z["dist"], z["bearing"], z["node_ptr"]
                out.meta = {k: z[f"meta_{k}"] for k in GRAPH_FIELDS}
        except (KeyError, ValueError, OSError) as err:  # object arrays raise ValueError
            raise ValueError(f"{path}: not a giwt graph store, refused ({err})") from err
        return out

    def label_balance(self) -> dict:
        """Counts and the left share of the labels."""
        y = np.asarray(self.meta["y"])
        return {
            "graphs": int(len(y)),
            "left": int((y == 0).sum()),
            "right": int((y == 1).sum()),
            "left_share": float((y == 0).mean()) if len(y) else float("nan"),
            "mean_nodes": float(np.diff(self.node_ptr).mean()) if len(y) else 0.0,
        }
