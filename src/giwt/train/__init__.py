"""Train stage (docs/design.md#models): the Hydra training app and model checkpoints."""

from giwt.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from giwt.train.loop import evaluate, train
from giwt.train.runtime import pick_device, resolve_device, resolve_runtime

__all__ = [
    "CheckpointError",
    "evaluate",
    "load_checkpoint",
    "pick_device",
    "resolve_device",
    "resolve_runtime",
    "save_checkpoint",
    "train",
]
