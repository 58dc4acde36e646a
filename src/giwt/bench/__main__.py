"""Command line of :mod:`giwt.bench`: run the chosen benchmarks, one JSON line each."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from giwt.bench import BENCHES


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def main(argv: list[str] | None = None) -> dict:
    """Run the chosen benchmarks and print one JSON line each."""
    parser = argparse.ArgumentParser(prog="python -m giwt.bench",
                                     description=__import__("giwt.bench").bench.__doc__)
    parser.add_argument("which", nargs="*", default=["all"], choices=[*BENCHES, "all"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"],
                        help="where the train benchmark runs (cuda: needs a GPU)")
    parser.add_argument("--rounds", type=int, default=5, help="old/new alternations (train)")
    parser.add_argument("--models", nargs="+", default=None,
                        choices=["cnn", "sage", "gat", "giwt"], help="train bench: models")
    parser.add_argument("--compile", action="store_true",
                        help="train bench: torch.compile the new path")
    args = parser.parse_args(argv)
    names = list(BENCHES) if "all" in args.which else args.which
    results = {}
    for name in names:
        t0 = time.perf_counter()
        kwargs = {"seed": args.seed}
        if name == "train":
            kwargs.update(device=args.device, rounds=args.rounds, compile_model=args.compile)
            if args.models:
                kwargs["models"] = tuple(args.models)
        results[name] = _jsonable(BENCHES[name](**kwargs))
        results[name]["bench_seconds"] = round(time.perf_counter() - t0, 2)
        print(json.dumps({name: results[name]}), flush=True)
    return results


if __name__ == "__main__":
    main()
