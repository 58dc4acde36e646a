"""Data stage: star-graph samples, expert shards, 3:1:1 splits by map, the PyG dataset.

See docs/design.md#expert-datasets.

Names are imported lazily, so the light steps (scene sets) do not pay for torch.
"""

import importlib

_EXPORTS = {
    "DatasetMismatchError": "giwt.data.dataset",
    "ExpertGraphDataset": "giwt.data.dataset",
    "load_split": "giwt.data.dataset",
    "generate_shard": "giwt.data.generate",
    "merge_shards": "giwt.data.generate",
    "split_of_scenes": "giwt.data.generate",
    "build_graph": "giwt.data.graph",
    "GraphStore": "giwt.data.store",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'giwt.data' has no attribute {name!r}")
