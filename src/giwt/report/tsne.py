"""t-SNE of a trained model's features at four depths (paper Fig. 5).

See docs/design.md#experiments-and-outputs.

:func:`tsne_features` runs a checkpoint on a sample of a test split and keeps node 0's
features at the input (the flattened local map), after the encoder, after the graph
layer and at the mapper's hidden ("final") layer, with the expert labels.
:func:`plot_tsne` embeds each set in 2-D with scikit-learn's t-SNE and colours the points
by label (blue left, red right, as in the paper). A fixed seed repeats both steps.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from giwt.report.figures import (  # noqa: E402
    LABEL_COLOURS,
    LABEL_NAMES,
    TEXT_WIDTH,
    save_figure,
    set_paper_style,
)
from giwt.utils import atomic_path  # noqa: E402

#: The feature sets, in panel order, with their panel titles.
STAGES = {"input": "input", "encoder": "encoder", "graph": "graph layer", "final": "final layer"}


def sample_indices(n_graphs: int, n_samples: int, seed: int) -> np.ndarray:
    """``min(n_samples, n_graphs)`` distinct graph indices drawn with ``seed``, sorted."""
    if n_graphs == 0:
        raise ValueError("tsne: the test split holds no graphs")
    rng = np.random.default_rng(seed)
    k = min(int(n_samples), n_graphs)
    return np.sort(rng.choice(n_graphs, size=k, replace=False))


def tsne_features(
    checkpoint: str | os.PathLike,
    store_files: Sequence[str | os.PathLike],
    n_samples: int,
    seed: int,
    batch_size: int = 128,
) -> dict[str, np.ndarray]:
    """Node-0 features of a trained model on a sample of test graphs.

    Args:
        checkpoint: a ``giwt.train`` checkpoint (GIWT for the paper's figure; any model
            with ``forward_features`` works).
        store_files: test-split graph stores (``GraphStore`` ``.npz``), pooled.
        n_samples: graphs to draw (all of them when the splits hold fewer).
        seed: seed of the draw.
        batch_size: graphs per forward pass.

    Returns:
        ``input`` (n, 2 * S * S), ``encoder`` (n, F), ``graph`` (n, F), ``final`` (n, H)
        as float32, ``labels`` (n,) int64 (0 left, 1 right) and ``indices`` (n,) of the
        drawn graphs in the pooled store.
    """
    import torch

    from giwt.data.store import GraphStore
    from giwt.train import load_checkpoint

    if not store_files:
        raise ValueError("tsne_features: no test split files given")
    model, _ = load_checkpoint(checkpoint)
    stores = [GraphStore.load(f) for f in store_files]
    store = stores[0] if len(stores) == 1 else GraphStore.concat(stores)
    idx = sample_indices(len(store), n_samples, seed)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in STAGES}
    with torch.no_grad():
        for a in range(0, len(idx), batch_size):
            out = model.forward_features(store.batch(idx[a : a + batch_size]))
            for k in STAGES:
                parts[k].append(out[k].detach().cpu().numpy().astype(np.float32))
    feats = {k: np.concatenate(v) for k, v in parts.items()}
    feats["labels"] = np.asarray(store.meta["y"])[idx].astype(np.int64)
    feats["indices"] = idx.astype(np.int64)
    return feats


def save_features(npz: str | os.PathLike, features: dict[str, np.ndarray]) -> Path:
    """Write the feature sets to ``npz`` (uncompressed, fixed zip timestamps), atomically."""
    for key in (*STAGES, "labels"):
        if key not in features:
            raise ValueError(f"save_features: feature set {key!r} missing")
    with atomic_path(npz) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in features.items()})
    return Path(npz)


def load_features(npz: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a features file written by :func:`save_features`."""
    with np.load(npz) as z:
        return {k: z[k] for k in z.files}


def embed(
    x: np.ndarray, perplexity: float, seed: int, max_iter: int = 1000
) -> tuple[np.ndarray, float]:
    """2-D t-SNE of ``x`` (PCA init); returns the embedding and the perplexity used.

    scikit-learn requires perplexity < n_samples, so it is clipped to n - 1 (and at
    least 1). ``max_iter`` is the number of gradient steps (at least 250).
    """
    from sklearn.manifold import TSNE

    n = len(x)
    if n < 3:
        raise ValueError(f"t-SNE needs at least 3 samples, got {n}")
    used = float(min(perplexity, n - 1))
    used = max(used, 1.0)
    tsne = TSNE(
        n_components=2,
        perplexity=used,
        init="pca",
        random_state=seed,
        learning_rate="auto",
        max_iter=int(max_iter),
    )
    return tsne.fit_transform(np.asarray(x, dtype=np.float64)), used


def knn_agreement(points: np.ndarray, labels: np.ndarray, k: int = 5) -> float:
    """Share of points whose label is the majority label of their k nearest neighbours
    (leave-one-out, ties count as disagreement): how well the classes separate.
    """
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    k = min(k, len(points) - 1)
    near = np.argsort(d, axis=1, kind="stable")[:, :k]
    same = (labels[near] == labels[:, None]).sum(axis=1)
    return float(np.mean(same * 2 > k))


def plot_tsne(
    features_npz: str | os.PathLike,
    stem: str | os.PathLike,
    perplexity: float,
    seed: int,
    max_iter: int = 1000,
    formats: Sequence[str] | None = None,
) -> dict:
    """Four t-SNE panels (input, encoder, graph layer, final layer) coloured by label.

    Each panel title gives the 5-NN label agreement in the embedding, a number for how
    well left and right separate.

    Args:
        features_npz: a file written by :func:`save_features`.
        stem: output path without extension.
        perplexity: t-SNE perplexity (``report.tsne_perplexity``), clipped below n.
        seed: ``random_state`` of every embedding.
        max_iter: gradient steps of each embedding.
        formats: see :func:`giwt.report.figures.save_figure`.

    Returns:
        ``{"embeddings": {stage: (n, 2)}, "perplexity": used, "knn": {stage: share},
        "paths": [...]}``.
    """
    feats = load_features(features_npz)
    labels = feats["labels"].astype(np.int64)
    set_paper_style()
    fig, axes = plt.subplots(1, len(STAGES), figsize=(TEXT_WIDTH, TEXT_WIDTH / 4 + 0.5))
    embeddings, knn, used = {}, {}, float(perplexity)
    for ax, (key, title) in zip(axes, STAGES.items(), strict=True):
        pts, used = embed(feats[key], perplexity, seed, max_iter)
        embeddings[key] = pts
        knn[key] = knn_agreement(pts, labels)
        for lab in (0, 1):
            m = labels == lab
            ax.scatter(
                pts[m, 0],
                pts[m, 1],
                s=4,
                color=LABEL_COLOURS[lab],
                alpha=0.8,
                linewidths=0,
                label=LABEL_NAMES[lab],
            )
        ax.set_title(f"{title} (5-NN {knn[key]:.2f})")
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0].legend(loc="upper left", bbox_to_anchor=(0, -0.02), ncol=2, markerscale=2)
    return {
        "embeddings": embeddings,
        "perplexity": used,
        "knn": knn,
        "paths": save_figure(fig, stem, formats),
    }
