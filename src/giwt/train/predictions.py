"""Per-graph test predictions written beside ``metrics.json``.

See docs/design.md#experiments-and-outputs.

The tables bootstrap over test graphs (:mod:`giwt.stats`), so each training run
keeps, for every graph of its test split in split order: its index, the expert label,
the predicted label, whether they agree, and the seed of its map (for a bootstrap over
maps). The file is a plain ``.npz`` of integer arrays, read back without pickle.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from giwt.utils import atomic_path

if TYPE_CHECKING:
    from giwt.data.store import GraphStore

#: The arrays of a predictions file and their dtypes (labels: 0 = left, 1 = right).
FIELDS = {
    "index": np.int64,  # graph index within the (pooled) test split
    "label": np.uint8,  # the A* expert label
    "predicted": np.uint8,  # argmax of the model's logits
    "correct": np.uint8,  # predicted == label
    "scene_seed": np.int64,  # the map the graph comes from
}
FILE_NAME = "test_predictions.npz"


def test_predictions(predicted: np.ndarray, store: GraphStore) -> dict[str, np.ndarray]:
    """The :data:`FIELDS` arrays of a split from its predicted labels (store order).

    Args:
        predicted: (len(store),) argmax of the model's logits (0 = left, 1 = right), as
            :func:`giwt.train.loop.evaluate` returns them.
        store: the split that was predicted.
    """
    predicted = np.asarray(predicted).astype(np.uint8)
    label = np.asarray(store.meta["y"]).astype(np.uint8)
    if len(predicted) != len(label):
        raise ValueError(f"{len(predicted)} predictions for a split of {len(label)} graphs")
    return {
        "index": np.arange(len(label), dtype=np.int64),
        "label": label,
        "predicted": predicted,
        "correct": (predicted == label).astype(np.uint8),
        "scene_seed": np.asarray(store.meta["scene_seed"]).astype(np.int64),
    }


def write_predictions(path: str | os.PathLike, preds: dict[str, np.ndarray]) -> None:
    """Write the prediction arrays to ``path`` (.npz) atomically, checking their fields.

    Raises:
        ValueError: a field is missing or the arrays differ in length.
    """
    _check(preds, path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **{k: np.asarray(preds[k], dtype=t) for k, t in FIELDS.items()})


def read_predictions(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a file written by :func:`write_predictions` (no pickle).

    Raises:
        FileNotFoundError: no such file.
        ValueError: not a predictions file (the message names the file and the reason).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such predictions file")
    try:
        with np.load(path, allow_pickle=False) as z:
            preds = {k: z[k] for k in FIELDS}
    except (KeyError, ValueError, OSError) as err:
        raise ValueError(f"{path}: not a test predictions file ({err})") from err
    _check(preds, path)
    return preds


def _check(preds: dict[str, np.ndarray], where) -> None:
    missing = sorted(set(FIELDS) - set(preds))
    if missing:
        raise ValueError(f"{where}: predictions lack the field(s) {', '.join(missing)}")
    lengths = {k: len(preds[k]) for k in FIELDS}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"{where}: prediction arrays differ in length {lengths}")
    correct = np.asarray(preds["predicted"]) == np.asarray(preds["label"])
    if not np.array_equal(correct.astype(np.uint8), np.asarray(preds["correct"], np.uint8)):
        raise ValueError(f"{where}: field 'correct' disagrees with predicted == label")
