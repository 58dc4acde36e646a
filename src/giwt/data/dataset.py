"""The PyTorch Geometric dataset of one split, pooled over one or more expert datasets."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig
from torch_geometric.data import Data, Dataset

from giwt.config import KEYPOINTS, fov_tag
from giwt.data.store import GraphStore

#: Directory under ``paths.data_dir`` of each ``data.keypoints`` mode (SPEC D12).
KEYPOINT_DIRS = dict(zip(KEYPOINTS, ("datasets", "planner"), strict=True))


class DatasetMismatchError(ValueError):
    """A dataset split is missing, empty, or was built with other sensing parameters."""


def dataset_dir(cfg: DictConfig, name: str, r_fov: float | None = None) -> Path:
    """Directory of dataset ``name`` built at ``r_fov`` (the config's radius by default).

    The root is ``data.dagger_dir`` when set (a DAgger round, SPEC D13), else the
    ``data.keypoints`` mode's directory under ``paths.data_dir`` (SPEC D12).
    """
    r = cfg.sensor.r_fov if r_fov is None else r_fov
    d = cfg.data
    root = (Path(d.dagger_dir) if d.dagger_dir is not None
            else Path(cfg.paths.data_dir) / KEYPOINT_DIRS[d.keypoints])
    return root / name / fov_tag(r)


class ExpertGraphDataset(Dataset):
    """Star-graph samples of one split (SPEC 4), read from one or more store files.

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
                        f"{f}: built with {key}={have}, but the model config expects {key}={want}")
            stores.append(store)
        if not stores:
            raise DatasetMismatchError("no dataset files given")
        self.store = GraphStore.concat(stores)
        if len(self.store) == 0:  # a pooled member may be empty, the pool may not
            names = ", ".join(str(f) for f in files)
            raise DatasetMismatchError(f"{names}: the split is empty (0 graphs)")
        self.files = [Path(f) for f in files]

    def len(self) -> int:
        return len(self.store)

    def get(self, idx: int) -> Data:
        return self.store[idx]


def load_split(cfg: DictConfig, split: str, expected: dict | None = None) -> ExpertGraphDataset:
    """The ``split`` (train/test/val) of the pooled datasets ``cfg.data.datasets``."""
    if split not in ("train", "test", "val"):
        raise ValueError(f"split={split!r}: must be train, test or val")
    files = [dataset_dir(cfg, name) / f"{split}.npz" for name in cfg.data.datasets]
    missing = [str(f) for f in files if not f.exists()]
    if missing:
        raise DatasetMismatchError(
            f"dataset split missing: {', '.join(missing)} (build it with `snakemake -j2 datasets`)")
    return ExpertGraphDataset(files, expected)
