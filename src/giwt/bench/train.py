"""``python -m giwt.bench train``: training throughput of each model on the CPU (SPEC 9)."""

from __future__ import annotations

from typing import Any


def run(cfg: Any, seed: int = 0) -> dict:
    """Training throughput (graphs/s, forward + backward + step) of each model on the CPU."""
    import torch

    from giwt.models import benchmark_throughput

    torch.set_num_threads(int(cfg.trainer.threads))
    widths = list(cfg.model.encoder_channels)
    return {name: benchmark_throughput(name, seed=seed, encoder_channels=widths)
            for name in ("cnn", "sage", "gat", "giwt")}
