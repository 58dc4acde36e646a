"""Bench stage: each kernel beside its baseline, on the same inputs, in one process.

See docs/design.md#performance-targets.

``python -m giwt.bench lidar|astar|expert|sim|train|all`` prints one JSON line per
benchmark. :data:`BENCHES` is the one registry of them: name -> the module whose
``run(cfg, seed)`` measures it. Nothing here is asserted by the unit tests; the README
records the printed figures.
"""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple


class Bench(NamedTuple):
    """A registered benchmark: the module whose ``run(cfg, seed) -> dict`` measures it."""

    module: str
    summary: str


#: Benchmark name -> :class:`Bench`; the CLI's subcommands are read from it.
BENCHES: dict[str, Bench] = {
    "lidar": Bench("giwt.bench.lidar", "fast caster vs pybullet rayTestBatch: rays/s"),
    "astar": Bench("giwt.bench.astar", "numba A* vs heapq A*: queries/s on 400 x 400 grids"),
    "expert": Bench("giwt.bench.expert", "expert samples/s of the data stage"),
    "sim": Bench("giwt.bench.sim", "real-time factor of a Task II episode, 15 robots"),
    "train": Bench("giwt.bench.train", "training graphs/s of each model on the CPU"),
}


def run(name: str, cfg: Any, seed: int = 0, **options: Any) -> dict:
    """Run the benchmark ``name`` of :data:`BENCHES` with ``cfg`` (and the module's own
    CLI ``options``, see :func:`add_arguments`); returns its report.
    """
    if name not in BENCHES:
        raise ValueError(f"unknown benchmark {name!r}: choose one of {', '.join(BENCHES)}")
    return importlib.import_module(BENCHES[name].module).run(cfg, seed=seed, **options)


def add_arguments(name: str, parser: Any) -> None:
    """Add the options of benchmark ``name`` (its module's ``add_arguments``, if any)."""
    hook = getattr(importlib.import_module(BENCHES[name].module), "add_arguments", None)
    if hook is not None:
        hook(parser)


__all__ = ["BENCHES", "Bench", "add_arguments", "run"]
