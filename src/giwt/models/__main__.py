"""``python -m giwt.models [--bench] [--threads N] [--widths 8 16 32]``.

Without ``--bench``: builds every network of ``conf/model/`` on a tiny hard-coded batch of
star graphs and prints their (left, right) probabilities (``giwt_best`` is skipped, with the
reason, until the ablation's choice file exists). With ``--bench``: prints the CPU training
throughput of each network along the old fp32 path
(:func:`giwt.bench.train.benchmark_throughput`), one JSON line each.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
import torch
from torch_geometric.data import Batch

from giwt.config import ConfigError
from giwt.models.build import build_model
from giwt.models.synthetic_graphs import star_graph
from giwt.registry import snapshot_models


def demo_batch(map_size: int = 21, r_fov: float = 2.5) -> Batch:
    """Two hand-made star graphs: a robot alone, and one with neighbours left and behind."""
    maps = np.zeros((3, 2, map_size, map_size), dtype=np.uint8)
    maps[:, 1] = 1  # everything observed free ...
    maps[0, 0, :, map_size // 2 + 2] = 1  # ... but a wall just ahead of robot 0
    maps[0, 1, :, map_size // 2 + 2 :] = 0
    alone = star_graph(maps[:1], [], r_fov, y=0)
    team = star_graph(maps, [[0.0, 1.5], [-1.2, 0.0]], r_fov, y=0)  # [m] left, behind
    return Batch.from_data_list([alone, team])


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the demo (or the benchmark) and return what it printed, by model."""
    parser = argparse.ArgumentParser(prog="python -m giwt.models", description=__doc__)
    parser.add_argument("--bench", action="store_true", help="measure training throughput")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument(
        "--widths",
        type=int,
        nargs=3,
        default=None,
        help="encoder_channels (default: the model config's)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    overrides = {} if args.widths is None else {"encoder_channels": args.widths}
    results: dict[str, Any] = {}
    for name in snapshot_models():  # every model, in display order
        try:
            build_model(name, map_size=21, **overrides)
        except ConfigError as err:  # giwt_best before the ablation has chosen its variant
            results[name] = {"skipped": str(err)}
            print(json.dumps({name: results[name]}), flush=True)
            continue
        if args.bench:
            from giwt.bench.train import benchmark_throughput

            results[name] = benchmark_throughput(name, **overrides)
        else:
            torch.manual_seed(0)
            model = build_model(name, map_size=21, **overrides).eval()
            with torch.no_grad():
                prob = torch.softmax(model(demo_batch()), dim=1)
            results[name] = {"p_left": prob[:, 0].tolist(), "p_right": prob[:, 1].tolist()}
        print(json.dumps({name: results[name]}), flush=True)
    return results


if __name__ == "__main__":
    main()
