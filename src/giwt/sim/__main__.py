"""``python -m giwt.sim scene=PATH [policy=NAME] [checkpoint=PATH] [moving=all] ...``.

Runs one episode and prints the :class:`giwt.sim.EpisodeResult` as JSON. Arguments are
Hydra-style ``key=value`` pairs:

- ``scene`` (required): a ``giwt-scene/1`` JSON file.
- ``policy`` (default right), ``checkpoint``, ``moving`` (observed | all), ``observed``
  (default 0), ``max_time`` [s] (default sim.max_time), ``seed`` (default 0).
- ``traces`` (true | false, default true): include trajectories and mode traces.
- ``out``: also write the JSON to this file.
- any other ``group.key=value`` is a config override, e.g. ``sensor.backend=pybullet``.

Bad input (an unknown policy, a missing or mismatched checkpoint, a start inside an
obstacle, a goal outside the map, a malformed scene) exits with status 2 and a message.
"""

from __future__ import annotations

import json
import sys

from giwt.config import ConfigError, compose_cfg
from giwt.utils import write_json

USAGE = (
    "usage: python -m giwt.sim scene=PATH [policy=NAME] [checkpoint=PATH] "
    "[moving=observed|all] [observed=I] [max_time=S] [seed=N] [traces=true|false] "
    "[out=PATH] [group.key=value ...]"
)
_KEYS = ("scene", "policy", "checkpoint", "moving", "observed", "max_time", "seed", "traces", "out")


def parse_args(argv: list[str]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into episode options and config overrides.

    Raises:
        ValueError: an argument without ``=``, an unknown plain key, or no scene.
    """
    opts: dict[str, str] = {}
    overrides: list[str] = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep:
            raise ValueError(f"argument {arg!r} is not key=value\n{USAGE}")
        if key in _KEYS:
            opts[key] = value
        elif "." in key.lstrip("+~"):
            overrides.append(arg)
        else:
            raise ValueError(
                f"unknown argument {key!r}: expected one of {', '.join(_KEYS)} "
                f"or a config override group.key=value\n{USAGE}"
            )
    if "scene" not in opts:
        raise ValueError(f"scene=PATH is required\n{USAGE}")
    return opts, overrides


def _bool(value: str) -> bool:
    if value.lower() in ("true", "1", "yes"):
        return True
    if value.lower() in ("false", "0", "no"):
        return False
    raise ValueError(f"traces={value!r}: must be true or false")


def main(argv: list[str] | None = None) -> dict:
    """Run the episode described by ``argv`` and print its JSON; returns the dict."""
    from giwt.sim.episode import run_episode
    from giwt.world import Scene

    opts, overrides = parse_args(sys.argv[1:] if argv is None else argv)
    cfg = compose_cfg(overrides)
    scene = Scene.load(opts["scene"])
    result = run_episode(
        scene,
        policy=opts.get("policy", "right"),
        moving=opts.get("moving", "observed"),
        observed=int(opts.get("observed", 0)),
        max_time=float(opts["max_time"]) if "max_time" in opts else None,
        seed=int(opts.get("seed", 0)),
        checkpoint=opts.get("checkpoint"),
        cfg=cfg,
    )
    out = result.to_dict(traces=_bool(opts.get("traces", "true")))
    if "out" in opts:
        write_json(opts["out"], out)
    print(json.dumps(out))
    return out


if __name__ == "__main__":  # pragma: no cover
    try:
        main()
    except (ValueError, ConfigError) as err:  # PolicyError, SceneFormatError, CheckpointError
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
