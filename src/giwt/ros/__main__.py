"""``python -m giwt.ros {planner,sim,setup,team,bench}``: nodes, the bridge, setup, timings.

Examples::

    python -m giwt.ros setup                      # make Debian's rospy visible to this Python
    python -m giwt.ros planner --ns robot0 --policy right
    python -m giwt.ros planner --ns robot3 --checkpoint model.pt planner.r_goal=0.4
    python -m giwt.ros sim --scene scene.json --record run.json
    python -m giwt.ros team --scene scene.json --policy left --max-time 60 --out run/
    python -m giwt.ros bench                      # latency and the 15-robot RTF

Trailing ``key=value`` arguments are Hydra overrides of ``conf/``; private ROS parameters
named like conf values (``_planner/r_goal:=0.4``) override them too.
"""

from __future__ import annotations

import argparse
import re
import sys


def parser() -> argparse.ArgumentParser:
    """The command-line parser of the three subcommands."""
    p = argparse.ArgumentParser(prog="python -m giwt.ros", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    pl = sub.add_parser("planner", help="run one DHbug planner node")
    pl.add_argument("--ns", required=True, help="robot namespace, e.g. robot0")
    pl.add_argument(
        "--index",
        type=int,
        default=None,
        help="robot index = priority (default: the digits ending --ns)",
    )
    pl.add_argument("--policy", default=None, help="left, right, random or astar")
    pl.add_argument("--checkpoint", default=None, help="a trained model checkpoint")
    pl.add_argument("--scene", default=None, help="the map (needed by --policy astar)")
    pl.add_argument("--seed", type=int, default=0, help="seed of --policy random")
    pl.add_argument(
        "--lockstep",
        action="store_true",
        help="run on /clock in lock-step with `giwt.ros sim` (deterministic)",
    )
    pl.add_argument(
        "--team-size",
        type=int,
        default=1,
        help="robots on the team topic (--lockstep waits for all of them)",
    )
    pl.add_argument("--record", default=None, help="write decisions and ticks here on exit")
    pl.add_argument("overrides", nargs="*", help="Hydra overrides, key=value")
    sm = sub.add_parser("sim", help="run the simulator as a ROS world")
    sm.add_argument("--scene", required=True, help="scene JSON file")
    sm.add_argument(
        "--robots",
        type=int,
        nargs="*",
        default=None,
        help="robots driven by planner nodes (default: all)",
    )
    sm.add_argument("--max-time", type=float, default=None, help="[s] (default: sim.max_time)")
    sm.add_argument("--record", default=None, help="write trajectories and timings here")
    sm.add_argument("overrides", nargs="*", help="Hydra overrides, key=value")
    sub.add_parser("setup", help="write the .pth that makes Debian's rospy importable")
    tm = sub.add_parser("team", help="roscore + the bridge + one lock-stepped node per robot")
    tm.add_argument("--scene", required=True)
    tm.add_argument("--policy", default=None)
    tm.add_argument("--checkpoint", default=None)
    tm.add_argument("--max-time", type=float, required=True, help="[s] simulated")
    tm.add_argument("--out", required=True, help="logs and records")
    tm.add_argument("overrides", nargs="*", help="Hydra overrides, key=value")
    bn = sub.add_parser("bench", help="scan -> cmd_vel latency and the 15-robot RTF")
    bn.add_argument("--out", default="results/bench/ros")
    bn.add_argument("--sim-seconds", type=float, default=20.0)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    raw = sys.argv[1:] if argv is None else argv
    args = parser().parse_args([a for a in raw if ":=" not in a])  # ROS remaps stay in argv
    if args.command == "setup":
        from giwt.ros.env import RosUnavailable, write_pth

        try:
            print(write_pth())
        except RosUnavailable as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        return 0
    if args.command == "planner":
        if args.index is None:
            m = re.search(r"(\d+)$", args.ns)
            if m is None:
                print(
                    f"error: --ns {args.ns!r} ends in no robot index: give --index", file=sys.stderr
                )
                return 2
            args.index = int(m.group(1))
        from giwt.ros.node import run_planner

        return run_planner(args)
    if args.command in ("team", "bench"):
        import json

        from giwt.ros.env import import_ros

        import_ros()
        if args.command == "bench":
            from giwt.ros.bench import benchmark_ros

            print(json.dumps(benchmark_ros(args.out, args.sim_seconds), indent=1))
            return 0
        from giwt.ros.launch import run_team

        turn = (
            ["--checkpoint", args.checkpoint]
            if args.checkpoint
            else ["--policy", args.policy or ""]
        )
        rec = run_team(args.scene, args.out, turn, args.max_time, overrides=args.overrides)
        print(json.dumps({k: rec[k] for k in ("sim_time", "collisions", "rtf")}))
        return 0
    from giwt.ros.bridge import run_sim

    return run_sim(args)


if __name__ == "__main__":
    sys.exit(main())
