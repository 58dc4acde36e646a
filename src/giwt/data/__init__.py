"""Data stage (SPEC 4): star-graph samples, expert shards, 3:1:1 splits by map, the PyG dataset."""

from giwt.data.dataset import DatasetMismatchError, ExpertGraphDataset, load_split
from giwt.data.generate import generate_shard, merge_shards, split_of_scenes
from giwt.data.graph import build_graph
from giwt.data.store import GraphStore

__all__ = [
    "DatasetMismatchError",
    "ExpertGraphDataset",
    "GraphStore",
    "build_graph",
    "generate_shard",
    "load_split",
    "merge_shards",
    "split_of_scenes",
]
