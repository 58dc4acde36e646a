"""Launch a ROS world from Python: roscore on a free port, the bridge and N planner nodes.

roslaunch needs a catkin package to name a node; these helpers start the same processes
with :mod:`subprocess` instead (each in its own process group, stopped with SIGINT), for
``python -m giwt.ros team`` and ``python -m giwt.ros bench``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from giwt.utils import default_sigint

SRC = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A free TCP port on localhost."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RosWorld:
    """A private roscore and the child processes that use it.

    Args:
        logdir: where each child's output goes (``<name>.log``).
        timeout: [s] to wait for the master to come up.
    """

    def __init__(self, logdir, timeout: float = 60.0) -> None:
        import rosgraph

        self.logdir = Path(logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.uri = f"http://127.0.0.1:{free_port()}"
        self.env = dict(
            os.environ,
            ROS_MASTER_URI=self.uri,
            ROS_HOSTNAME="127.0.0.1",
            ROS_HOME=str(self.logdir / "ros"),
            PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
        )
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.start("roscore", ["roscore", "-p", self.uri.rsplit(":", 1)[1]])
        self.master = rosgraph.Master("/giwt_launch", master_uri=self.uri)
        t0 = time.monotonic()
        while not self.master.is_online():
            if time.monotonic() - t0 > timeout:
                self.close()
                raise TimeoutError(f"roscore did not come up in {timeout} s; see {logdir}")
            time.sleep(0.2)

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        """Start a child with this world's ROS environment."""
        log = open(self.logdir / f"{name}.log", "w")
        p = subprocess.Popen(
            argv,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=default_sigint,
        )
        self.procs.append((name, p))
        return p

    def giwt(self, name: str, *args: str) -> subprocess.Popen:
        """Start ``python -m giwt.ros ARGS``."""
        return self.start(name, [sys.executable, "-m", "giwt.ros", *args])

    def interrupt(self, p: subprocess.Popen, timeout: float = 30.0) -> int:
        """Ctrl-C a child (its process group); returns its exit code."""
        os.killpg(p.pid, signal.SIGINT)
        return p.wait(timeout=timeout)

    def log(self, name: str) -> str:
        """A child's output so far."""
        return (self.logdir / f"{name}.log").read_text()

    def close(self) -> None:
        """Stop every child still running, newest first."""
        for _, p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()

    def __enter__(self) -> RosWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_team(
    scene_path,
    outdir,
    turn: list[str],
    max_time: float,
    robots: int | None = None,
    overrides: tuple[str, ...] = (),
) -> dict:
    """Roscore + the bridge + one lock-stepped node per robot; returns the bridge's record.

    Args:
        scene_path: scene JSON.
        outdir: logs and records (``sim.json``, ``node<i>.json``).
        turn: the nodes' turn arguments, e.g. ``["--policy", "right"]`` or
            ``["--checkpoint", PATH]``.
        max_time: [s] simulated.
        robots: drive robots 0..robots-1 (all of the scene when None).
        overrides: Hydra overrides for every process.
    """
    from giwt.world import Scene

    outdir = Path(outdir)
    n = len(Scene.load(scene_path).robots) if robots is None else int(robots)
    with RosWorld(outdir) as world:
        nodes = [
            world.giwt(
                f"node{i}",
                "planner",
                "--ns",
                f"robot{i}",
                *turn,
                "--lockstep",
                "--team-size",
                str(n),
                "--record",
                str(outdir / f"node{i}.json"),
                *overrides,
            )
            for i in range(n)
        ]
        sim = world.giwt(
            "sim",
            "sim",
            "--scene",
            str(scene_path),
            "--max-time",
            str(max_time),
            "--robots",
            *[str(i) for i in range(n)],
            "--record",
            str(outdir / "sim.json"),
            *overrides,
        )
        code = sim.wait()
        for p in nodes:
            world.interrupt(p)
        if code != 0:
            raise RuntimeError(f"the bridge exited with {code}: {world.log('sim')[-2000:]}")
    return json.loads((outdir / "sim.json").read_text())
