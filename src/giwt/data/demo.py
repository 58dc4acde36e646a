"""Data stage demo: label the key points of a few snapshots of one map into a store."""

from __future__ import annotations

from giwt.config import compose_cfg
from giwt.data.generate import expert_samples, store_attrs
from giwt.data.store import GraphStore
from giwt.world import generate_scene


def main(show: bool = False) -> dict:
    """Two snapshots of a Task II map: the graphs, their label balance and node counts."""
    cfg = compose_cfg(["data.snapshots_per_scene=2", "logger.enabled=false"])
    store = GraphStore(attrs=store_attrs(cfg))
    expert_samples(generate_scene("C", "II", seed=3, cfg=cfg), 0, cfg, store)
    store.finalize()
    if show and len(store):  # pragma: no cover
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2)
        for ax, channel in zip(axes, ("occupied", "free"), strict=True):
            ax.imshow(store[0].x[0, 0 if channel == "occupied" else 1].numpy(), origin="lower")
            ax.set_title(channel)
        plt.show()
    return store.label_balance()


if __name__ == "__main__":  # pragma: no cover
    print(main(show=True))
