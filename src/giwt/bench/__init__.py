"""``python -m giwt.bench [train] [--device cpu|cuda]``: speed ratios side by side.

Each benchmark runs the project's fast path and its baseline in this one process, on the
same inputs, and prints the throughput of both and their ratio (SPEC 9). Nothing here
asserts a time; the README records the printed figures.
"""

from giwt.bench.train import bench_train

#: benchmark name -> function(seed=..., device=...) returning a dict of figures.
BENCHES = {"train": bench_train}

__all__ = ["BENCHES", "bench_train"]
