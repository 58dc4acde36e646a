"""The t-SNE figure's feature sets scored as a number: leave-one-out k-NN of the label.

See docs/design.md#features-and-attention.

:func:`tsne_knn` scores the four feature sets of the t-SNE figure (node 0 at the input,
the encoder, the graph layer and the final layer) by the leave-one-out k-nearest-neighbour
accuracy of the label in the full feature space, each with its interval and its paired
difference to the input.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from giwt.config.digest import reads
from giwt.report.tsne import STAGES

log = logging.getLogger(__name__)

#: The feature set every other depth is compared with.
REFERENCE = "input"


def knn_correct(points: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """Whether each point's label wins the vote of its k nearest other points.

    Leave-one-out: a point is never its own neighbour. Distances are Euclidean in the full
    feature space (exact squared distances, ``scipy.spatial.distance.cdist``); points at
    equal distance are taken in index order (the lower index first). A point is classified
    correctly when its own label has more votes than every other label, so a tied vote is
    a miss (with two labels an odd k never ties).

    Args:
        points: (n, ...) features, flattened per point.
        labels: (n,) labels.
        k: neighbours of the vote, 1 <= k < n.

    Returns:
        (n,) bool.

    Raises:
        ValueError: lengths differ, or k is outside [1, n - 1].
    """
    from scipy.spatial.distance import cdist

    x = np.asarray(points, dtype=np.float64).reshape(len(points), -1)
    labels = np.asarray(labels)
    n = len(x)
    if labels.shape != (n,):
        raise ValueError(f"knn_correct: {n} points but labels of shape {labels.shape}")
    if not 1 <= int(k) < n:
        raise ValueError(f"knn_correct: k={k} needs 1 <= k < {n} (the points less one)")
    d = cdist(x, x, "sqeuclidean")
    np.fill_diagonal(d, np.inf)
    near = np.argsort(d, axis=1, kind="stable")[:, : int(k)]
    _, y = np.unique(labels, return_inverse=True)
    votes = np.zeros((n, int(y.max()) + 1), dtype=np.int64)
    np.add.at(votes, (np.repeat(np.arange(n), int(k)), y[near].ravel()), 1)
    own = votes[np.arange(n), y].copy()
    votes[np.arange(n), y] = -1
    return own > votes.max(axis=1)


def knn_table(features: Mapping[str, np.ndarray], k: int, n_boot: int, seed: int) -> pd.DataFrame:
    """The k-NN accuracy of the label at every depth of :data:`STAGES` and its difference
    to the input, each with its 95 % interval.

    The interval resamples the points (one generator seeded by ``seed``, so every depth
    resamples the same points): it bootstraps the points' leave-one-out outcomes, not the
    vote, which is taken once on all points.

    Args:
        features: the feature sets by stage name and ``labels`` (the t-SNE features file).
        k: neighbours of the vote (``fusion.features.knn``).
        n_boot: bootstrap draws (``report.bootstrap``).
        seed: resampling seed (the root ``seed``).

    Returns:
        One row per depth, in :data:`STAGES` order.
    """
    from giwt.stats import accuracy_interval, paired_difference_interval

    labels = np.asarray(features["labels"])
    correct = {s: knn_correct(features[s], labels, k).astype(np.float64)[None] for s in STAGES}
    rows = []
    for stage, title in STAGES.items():
        acc = accuracy_interval(correct[stage], n_boot=n_boot, seed=seed)
        row: dict[str, Any] = {"stage": stage, "depth": title, "points": len(labels), "k": int(k)}
        row.update(acc=acc.estimate, acc_lo=acc.lo, acc_hi=acc.hi)
        if stage == REFERENCE:
            row.update(diff_input=np.nan, diff_input_lo=np.nan, diff_input_hi=np.nan)
            row["diff_input_excludes_zero"] = False
        else:
            ci = paired_difference_interval(
                correct[stage], correct[REFERENCE], n_boot=n_boot, seed=seed
            )
            row.update(diff_input=ci.estimate, diff_input_lo=ci.lo, diff_input_hi=ci.hi)
            row["diff_input_excludes_zero"] = bool(ci.lo > 0 or ci.hi < 0)
        rows.append(row)
    return pd.DataFrame(rows)


def _knn_latex(frame: pd.DataFrame, caption_source: str, profile: str) -> str:
    """The LaTeX table of :func:`knn_table`'s frame: one row per depth."""
    from giwt.report.tables import format_interval, latex_table

    k = int(frame.k.iloc[0])
    cells = pd.DataFrame(
        {
            f"{k}-NN accuracy": [
                format_interval(r.acc, r.acc_lo, r.acc_hi, ".3f") for r in frame.itertuples()
            ],
            "minus input": [
                format_interval(r.diff_input, r.diff_input_lo, r.diff_input_hi, "+.3f")
                for r in frame.itertuples()
            ],
        },
        index=list(frame.depth),
    )
    caption = (
        f"Separability of the features (profile {profile or 'unknown'}): the leave-one-out "
        f"{k}-nearest-neighbour accuracy of the expert label from node 0's features at each "
        f"depth of {caption_source} ({int(frame.points.iloc[0])} test graphs, the t-SNE "
        "figure's sample), Euclidean in the full feature space, and each depth minus the "
        "input, paired on the points; 95\\% bootstrap intervals over the points in brackets."
    )
    none = pd.DataFrame(False, index=cells.index, columns=cells.columns)
    return latex_table(cells, none, caption, "table:tsne_knn")


@reads(
    "fusion.features.knn",
    "profile",
    "report.bootstrap",
    "report.tsne_checkpoint_data",
    "seed",
    "trainer.seeds",
)
def tsne_knn(cfg: DictConfig, features_npz: str | os.PathLike) -> tuple[pd.DataFrame, str]:
    """The k-NN table of the t-SNE features file (``results/figures/tsne_features.npz``):
    the CSV frame and its LaTeX.
    """
    from giwt.report.tsne import load_features

    frame = knn_table(
        load_features(features_npz),
        int(cfg.fusion.features.knn),
        int(cfg.report.bootstrap),
        int(cfg.seed),
    )
    source = (
        f"the t-SNE figure's GIWT checkpoint (seed {int(cfg.trainer.seeds[0])}) on "
        f"{cfg.report.tsne_checkpoint_data}"
    )
    log.info("tsne k-NN: %s", frame.to_dict("records"))
    return frame, _knn_latex(frame, source, str(cfg.profile))
