"""``python -m giwt.bench NAME [--seed N] [override ...]``: run benchmarks, print JSON lines.

NAME is a key of :data:`giwt.bench.BENCHES` or ``all``; the overrides are Hydra override
strings of the config every benchmark reads (e.g. ``sensor.beams=720``).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from giwt.bench import BENCHES, add_arguments, run


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def build_parser() -> argparse.ArgumentParser:
    """One subcommand per :data:`BENCHES` entry, plus ``all``."""
    parser = argparse.ArgumentParser(prog="python -m giwt.bench", description=__doc__)
    sub = parser.add_subparsers(dest="which", required=True, metavar="NAME")
    for name in [*BENCHES, "all"]:
        p = sub.add_parser(
            name, help="every benchmark in turn" if name == "all" else BENCHES[name].summary
        )
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. sensor.beams=720")
        if name != "all":
            add_arguments(name, p)
    return parser


def main(argv: list[str] | None = None) -> dict:
    """Run the chosen benchmarks and print one JSON line each."""
    from giwt.config import compose_cfg

    args = build_parser().parse_args(argv)
    cfg = compose_cfg(["logger.enabled=false", *args.overrides])
    names = list(BENCHES) if args.which == "all" else [args.which]
    results = {}
    for name in names:
        t0 = time.perf_counter()
        options = (
            {k: v for k, v in vars(args).items() if k not in ("which", "seed", "overrides")}
            if name == args.which
            else {}
        )
        results[name] = _jsonable(run(name, cfg, seed=args.seed, **options))
        results[name]["bench_seconds"] = round(time.perf_counter() - t0, 2)
        print(json.dumps({name: results[name]}), flush=True)
    return results


if __name__ == "__main__":
    main()
