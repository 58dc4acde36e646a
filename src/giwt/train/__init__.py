"""Train stage (SPEC 5): the Hydra training app and model checkpoints."""

from giwt.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from giwt.train.loop import evaluate, pick_device, train

__all__ = ["CheckpointError", "evaluate", "load_checkpoint", "pick_device", "save_checkpoint",
           "train"]
