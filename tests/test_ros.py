"""The ROS 1 layer: message conversion, node faults, and live runs via roscore.

Skipped, with the reason, only where ROS 1 is absent; GIWT_REQUIRE_ROS=1 (set by
``.ci/run``) turns that skip into a failure. The live tests start a real ``roscore`` on a
free port, the simulator bridge and planner nodes as separate processes, and compare with
the in-process :func:`giwt.sim.run_episode` of the same scene and policy.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import skip_or_fail

from giwt.config import compose_cfg
from giwt.planner import PolicyError
from giwt.ros import TeamState, pack_team, ros_available, unpack_team

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.ros


@pytest.fixture(scope="module", autouse=True)
def need_ros():
    """Skip where ROS 1 is absent; fail instead under GIWT_REQUIRE_ROS=1 (CI)."""
    if not ros_available():
        reason = (
            "ROS 1 not importable or roscore not on PATH (apt-get install ros-core "
            "python3-rospy ...; python -m giwt.ros setup)"
        )
        skip_or_fail(reason, "GIWT_REQUIRE_ROS")


@pytest.fixture(scope="module")
def cfg():
    return compose_cfg([])


def scan_msg(ranges, angle_min=-math.pi, inc=None, stamp=0.0):
    import rospy
    from sensor_msgs.msg import LaserScan

    r = np.asarray(ranges, dtype=np.float32)
    m = LaserScan()
    m.header.stamp = rospy.Time.from_sec(stamp)
    m.angle_min = angle_min
    m.angle_increment = 2 * math.pi / len(r) if inc is None else inc
    m.angle_max = m.angle_min + (len(r) - 1) * m.angle_increment
    m.range_max = 2.5
    m.ranges = r.tolist()
    return m


def make_core(cfg, goal=(2.0, 0.0), policy="right"):
    from giwt.ros.core import NodeCore, build_turn

    turn, model = build_turn(cfg, policy)
    core = NodeCore(0, cfg, turn, model)
    if goal is not None:
        core.on_goal(goal)
    return core


def feed(core, ranges, t, pose=(0.0, 0.0, 0.0), **kw):
    from giwt.planner import Odometry

    core.on_odom(Odometry(*pose, 0.0), t)
    core.on_scan(scan_msg(ranges, stamp=t, **kw), t)


# ---------------------------------------------------------------------------- conversion
class TestConvert:
    def test_team_layout_round_trip(self):
        """pack/unpack keep every field; the feature length is checked."""
        s = TeamState(3, 12.5, 1.0, -2.0, 0.5, 0.25, 1, np.arange(4, dtype=np.float32))
        back = unpack_team(pack_team(s))
        assert back[:7] == s[:7] and np.array_equal(back.feature, s.feature)
        assert unpack_team(pack_team(s._replace(feature=None))).feature is None
        with pytest.raises(ValueError, match="8 \\+ F"):
            unpack_team(pack_team(s)[:-1])

    def test_odometry_and_twist(self):
        """Odometry yaw from the quaternion, Twist linear.x / angular.z."""
        import rospy

        from giwt.planner import Twist
        from giwt.ros.convert import odom_from_msg, odom_to_msg, twist_from_msg, twist_to_msg

        for yaw in (-3.0, -0.4, 0.0, 1.2, 3.1):
            o = odom_from_msg(odom_to_msg((1.5, -2.0, yaw), 0.3, 0.1, rospy.Time(1), "map", "b"))
            assert (o.x, o.y, o.v) == (1.5, -2.0, 0.3) and o.yaw == pytest.approx(yaw, abs=1e-12)
        assert twist_from_msg(twist_to_msg(Twist(0.4, -0.2))) == (0.4, -0.2)


# ---------------------------------------------------------------------------- faults
class TestFaults:
    def test_beam_count_mismatch_names_both_and_stops(self, cfg, caplog):
        """180 beams against a 360-beam lidar: one error naming both, zero velocity."""
        core = make_core(cfg)
        with caplog.at_level(logging.ERROR, logger="giwt.ros"):
            feed(core, np.full(180, np.inf), 0.0)
            feed(core, np.full(180, np.inf), 0.1)
            twist, why = core.plan(0.1)
        errors = [r.getMessage() for r in caplog.records if r.levelno == logging.ERROR]
        assert len(errors) == 1 and "180 beams" in errors[0] and "sensor.beams=360" in errors[0]
        assert (twist.v, twist.w, why) == (0.0, 0.0, "scan")
        feed(core, np.full(360, np.inf), 0.2)  # a good scan: drives again
        twist, why = core.plan(0.2)
        assert why is None and twist.v > 0

    def test_angle_range_mismatch(self, cfg, caplog):
        """360 beams over a half circle: refused with both angle ranges named."""
        core = make_core(cfg)
        with caplog.at_level(logging.ERROR, logger="giwt.ros"):
            feed(core, np.full(360, np.inf), 0.0, angle_min=-math.pi / 2, inc=math.pi / 360)
        assert core.plan(0.0)[1] == "scan"
        assert "180.00 deg" in caplog.text and "360 deg" in caplog.text

    def test_stale_scan_or_odometry_stops_until_fresh(self, cfg, caplog):
        """Data older than ros.stale_after: zero velocity; fresh data: moving again."""
        from giwt.planner import Odometry

        core = make_core(cfg)
        feed(core, np.full(360, np.inf), 0.0)
        assert core.plan(0.0)[0].v > 0
        with caplog.at_level(logging.WARNING, logger="giwt.ros"):
            twist, why = core.plan(0.0 + cfg.ros.stale_after + 0.1)
        assert (twist.v, twist.w, why) == (0.0, 0.0, "stale") and "scan stale" in caplog.text
        core.on_scan(scan_msg(np.full(360, np.inf), stamp=0.7), 0.7)  # odometry still old
        assert core.plan(0.7)[1] == "stale" and "odometry stale" in caplog.text
        core.on_odom(Odometry(0.0, 0.0, 0.0, 0.0), 0.7)
        twist, why = core.plan(0.7)
        assert why is None and twist.v > 0

    def test_no_goal_and_goal_inside_obstacle(self, cfg, caplog):
        """No goal yet, or a goal inside a mapped obstacle: zero velocity and a log line."""
        core = make_core(cfg, goal=None)
        feed(core, np.full(360, np.inf), 0.0)
        with caplog.at_level(logging.WARNING, logger="giwt.ros"):
            assert core.plan(0.0) == (core.plan(0.0)[0], "goal")
        assert "no goal yet" in caplog.text
        occ = np.zeros((100, 100), dtype=bool)
        occ[40:60, 40:60] = True  # a 1 m block at [2, 3] m
        core.on_map(occ, (0.0, 0.0), 0.05)
        core.on_goal((2.5, 2.5))
        with caplog.at_level(logging.ERROR, logger="giwt.ros"):
            twist, why = core.plan(0.0)
        assert (twist.v, twist.w, why) == (0.0, 0.0, "goal") and "inside an obstacle" in caplog.text
        core.on_goal((2.5, 3.5))  # 0.5 m off the block: accepted
        assert core.goal_error is None

    def test_rep117_ranges(self, cfg):
        """NaN (invalid) and +inf (no return) read as free; -inf (too close) ahead stops v."""
        free = make_core(cfg)
        feed(free, np.full(360, np.inf), 0.0)
        nan = make_core(cfg)
        r = np.full(360, np.inf)
        r[::2] = np.nan
        feed(nan, r, 0.0)
        assert nan.plan(0.0)[0] == free.plan(0.0)[0] and free.plan(0.1)[0].v >= 0
        close = make_core(cfg)
        r = np.full(360, np.inf)
        r[170:191] = -np.inf  # beams within 10 deg of the heading
        feed(close, r, 0.0)
        assert close.plan(0.0)[0].v == 0.0


def test_bare_venv_imports_rospy_after_setup(tmp_path):
    """A newcomer's ``python -m venv`` (no pip, no system site packages) imports rospy and the
    message packages once the setup script has written its .pth, and nothing else of Debian's
    (its numpy) becomes visible.
    """
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    setup = subprocess.run(
        [str(python), str(ROOT / "src/giwt/ros/env.py")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert setup.returncode == 0, setup.stderr
    probe = (
        "import importlib.util, rospy, sensor_msgs.msg, geometry_msgs.msg, nav_msgs.msg, "
        "std_msgs.msg; print(rospy.__file__); "
        "print(importlib.util.find_spec('numpy') is None)"
    )
    out = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    where, no_numpy = out.stdout.split()
    assert str(venv) in where and no_numpy == "True", out.stdout


def test_ros_params_become_overrides():
    """Private parameters named like conf values override them; unknown names are refused."""
    from giwt.config import ConfigError
    from giwt.ros.params import to_overrides

    ov = to_overrides(
        {"planner": {"r_goal": 0.4}, "ros": {"team_topic": "/t2"}, "comm": {"require_los": False}}
    )
    assert ov == ["comm.require_los=false", "planner.r_goal=0.4", 'ros.team_topic="/t2"']
    c = compose_cfg(ov)
    assert (c.planner.r_goal, c.ros.team_topic, c.comm.require_los) == (0.4, "/t2", False)
    with pytest.raises(ConfigError, match="no_such"):
        compose_cfg(to_overrides({"planner": {"no_such": 1}}))


# ---------------------------------------------------------------------------- bad input
def tiny_checkpoint(path, overrides=()):
    """A random-weights cnn checkpoint written with the project's own writer."""
    import torch
    from omegaconf import OmegaConf

    from giwt.models import build_model_from_cfg
    from giwt.train import save_checkpoint

    mc = OmegaConf.to_container(
        compose_cfg(
            ["model=cnn", "model.encoder_channels=[4,4,8]", "model.feature_dim=16", *overrides]
        ).model,
        resolve=True,
    )
    torch.manual_seed(0)
    save_checkpoint(path, build_model_from_cfg(mc), mc, {"note": "random weights"})
    return path


def run_cli(*args, env=None, timeout=120):
    return subprocess.run(
        [sys.executable, "-m", "giwt.ros", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env or child_env({}),
        cwd=ROOT,
    )


def child_env(extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


class TestBadInput:
    def test_unknown_policy_and_missing_checkpoint(self, tmp_path):
        """Refused before any ROS call, the message naming the problem."""
        r = run_cli("planner", "--ns", "robot0", "--policy", "sideways")
        assert r.returncode == 2 and "unknown policy 'sideways'" in r.stderr
        r = run_cli("planner", "--ns", "robot0", "--checkpoint", str(tmp_path / "none.pt"))
        assert r.returncode == 2 and "none.pt: no such file" in r.stderr

    def test_checkpoint_map_size_disagrees_with_lidar(self, cfg, tmp_path):
        """A model trained for r_fov 2.0 m (81-cell maps) on a 2.5 m lidar is refused."""
        from giwt.ros.core import build_turn

        ckpt = tiny_checkpoint(tmp_path / "r2.pt", ["sensor.r_fov=2.0"])
        with pytest.raises(PolicyError, match="map_size=81 but the lidar has sensor.map_size=101"):
            build_turn(cfg, None, ckpt)
        with pytest.raises(PolicyError, match="astar.*--scene"):
            build_turn(cfg, "astar")
        with pytest.raises(PolicyError, match="--checkpoint"):
            build_turn(cfg, "giwt")


# ---------------------------------------------------------------------------- live
LATE_TEAM_NODE = """
import time
import rospy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray
from giwt.config import compose_cfg
from giwt.ros.convert import TeamState, stamp_of, team_to_msg

cfg = compose_cfg([])
rospy.init_node("late_team", disable_signals=True)
cmd = rospy.Publisher("/robot0/cmd_vel", Twist, queue_size=10)
team = rospy.Publisher(cfg.ros.team_topic, Float64MultiArray, queue_size=10)

def on_scan(msg):
    t = stamp_of(msg)
    cmd.publish(Twist())
    time.sleep(0.3)
    team.publish(team_to_msg(TeamState(0, t, 1.0, 3.0, 0.0, 0.0, 2 if t >= 0.5 - 1e-6 else 0,
                                       None)))

subs = [rospy.Subscriber("/clock", Clock, lambda m: None),
        rospy.Subscriber("/robot0/odom", Odometry, lambda m: None),
        rospy.Subscriber("/robot0/goal", PoseStamped, lambda m: None),
        rospy.Subscriber("/robot0/scan", LaserScan, on_scan, queue_size=10)]
try:
    while not rospy.is_shutdown():
        time.sleep(0.05)
except KeyboardInterrupt:
    pass
"""


@pytest.fixture
def ros_world(tmp_path):
    """A live roscore on a free port (:class:`giwt.ros.launch.RosWorld`) and its children."""
    from giwt.ros.launch import RosWorld

    with RosWorld(tmp_path) as world:
        yield world


def scene3():
    """Three robots round a wall and a pillar on an 8 m map (hand-built)."""
    from giwt.world import Box, Cylinder, Robot, Scene

    return Scene(
        size=(8.0, 8.0),
        obstacles=[Box((4.0, 4.0), (0.4, 3.0), 0.0), Cylinder((4.0, 6.4), 0.35)],
        robots=[
            Robot(np.array([1.0, 4.0]), 0.0, np.array([7.0, 4.2])),
            Robot(np.array([1.0, 1.5]), 0.0, np.array([7.0, 2.0])),
            Robot(np.array([7.0, 6.2]), math.pi, np.array([1.0, 6.5])),
        ],
    )


def echo_rows(path):
    """Rows of a ``rostopic echo -p`` capture as dicts."""
    lines = Path(path).read_text().splitlines()
    start = next(k for k, ln in enumerate(lines) if ln.startswith("%time"))  # after warnings
    return list(csv.DictReader(io.StringIO("\n".join(lines[start:]))))


@pytest.mark.slow
class TestLive:
    def test_three_nodes_match_run_episode(self, ros_world, tmp_path):
        """Bridge + 3 nodes (policy left) match the in-process run_episode.

        Goals reached, no collision, path lengths within 2 %, the same key-point decisions.
        """
        from giwt.sim import run_episode

        scene = scene3()
        scene.save(tmp_path / "scene.json")
        ref = run_episode(
            scene,
            "left",
            moving="all",
            max_time=120.0,
            cfg=compose_cfg(["sim.expert_labels=false"]),
        )
        assert ref.collisions == 0 and all(r.reached for r in ref.robots)
        nodes = [
            ros_world.giwt(
                f"node{i}",
                "planner",
                "--ns",
                f"robot{i}",
                "--policy",
                "left",
                "--lockstep",
                "--team-size",
                "3",
                "--record",
                str(tmp_path / f"node{i}.json"),
            )
            for i in range(3)
        ]
        sim = ros_world.giwt(
            "sim",
            "sim",
            "--scene",
            str(tmp_path / "scene.json"),
            "--max-time",
            "120",
            "--record",
            str(tmp_path / "sim.json"),
        )
        assert sim.wait(timeout=600) == 0, ros_world.log("sim")
        for i, p in enumerate(nodes):
            assert ros_world.interrupt(p) == 0, ros_world.log(f"node{i}")
        rec = json.loads((tmp_path / "sim.json").read_text())
        assert rec["collisions"] == 0
        for i, r in enumerate(ref.robots):
            live = rec["robots"][i]
            node = json.loads((tmp_path / f"node{i}.json").read_text())
            assert live["reached"] and node["reached"]
            assert live["finish_time"] == pytest.approx(r.time, abs=1e-6)
            assert live["path_length"] == pytest.approx(r.path_length, rel=0.02)
            want = [(round(d["time"], 1), d["choice"]) for d in r.decisions]
            got = [(round(d["stamp"], 1), d["choice"]) for d in node["decisions"]]
            assert got == want, (i, got, want)
            for d, e in zip(node["decisions"], r.decisions, strict=True):
                assert np.allclose(d["pose"][:2], e["pose"][:2], atol=0.02)
        assert sum(len(r.decisions) for r in ref.robots) >= 2  # the test sees decisions

    def test_team_message_after_cmd_vel_still_counts_for_its_tick(self, ros_world, tmp_path):
        """The finish tick is read from the team message of that tick, however late it comes.

        A scripted node answers each scan with a zero cmd_vel, then 0.3 s later with its team
        message, which says "static" from t = 0.5 s on. The bridge must wait for it: the
        robot finished at tick 5 - 1, so 0.4 s. Reading the states when the cmd_vel arrives
        would see the message one tick late and record 0.5 s (the CI failure of stop 16).
        """
        from giwt.world import Box, Robot, Scene

        Scene(
            size=(6.0, 6.0),
            obstacles=[Box((4.0, 3.0), (0.3, 1.0), 0.0)],
            robots=[Robot(np.array([1.0, 3.0]), 0.0, np.array([5.0, 3.0]))],
        ).save(tmp_path / "scene.json")
        script = tmp_path / "late_team.py"
        script.write_text(LATE_TEAM_NODE)
        node = ros_world.start("late", [sys.executable, str(script)])
        sim = ros_world.giwt(
            "sim",
            "sim",
            "--scene",
            str(tmp_path / "scene.json"),
            "--max-time",
            "5",
            "--record",
            str(tmp_path / "sim.json"),
        )
        assert sim.wait(timeout=300) == 0, ros_world.log("sim") + ros_world.log("late")
        ros_world.interrupt(node)
        rec = json.loads((tmp_path / "sim.json").read_text())
        assert rec["robots"][0]["reached"], ros_world.log("late")
        assert rec["robots"][0]["finish_time"] == pytest.approx(0.4, abs=1e-9)
        assert rec["ticks"] == 5  # it ended on the tick that brought the message

    def test_model_node_shares_features_and_stops_on_ctrl_c(self, ros_world, tmp_path):
        """One node with a checkpoint shares real features; Ctrl-C sends a last zero Twist.

        The team topic carries its encoded local map: the model's encoder on its scan in its
        goal frame, recomputed here from the scene.
        """
        import torch

        from giwt.data import build_graph
        from giwt.sensing import lidar_from_cfg
        from giwt.train import load_checkpoint
        from giwt.world import Box, Robot, Scene

        cfg = compose_cfg([])
        scene = Scene(
            size=(8.0, 8.0),
            obstacles=[Box((4.0, 4.0), (0.4, 3.0), 0.0)],
            robots=[Robot(np.array([1.0, 4.0]), 0.0, np.array([7.0, 4.2]))],
        )
        scene.save(tmp_path / "scene.json")
        ckpt = tiny_checkpoint(tmp_path / "cnn.pt")
        node = ros_world.giwt(
            "node0",
            "planner",
            "--ns",
            "robot0",
            "--checkpoint",
            str(ckpt),
            "--lockstep",
            "--record",
            str(tmp_path / "node0.json"),
        )
        team = ros_world.start("team", ["rostopic", "echo", "-p", "/team"])
        cmd = ros_world.start("cmd", ["rostopic", "echo", "-p", "/robot0/cmd_vel"])
        t0 = time.monotonic()
        while True:  # both echoes subscribed before the run starts
            _, subs, _ = ros_world.master.getSystemState()
            subs = dict(subs)
            if any("rostopic" in n for n in subs.get("/team", [])) and any(
                "rostopic" in n for n in subs.get("/robot0/cmd_vel", [])
            ):
                break
            assert time.monotonic() - t0 < 60
            time.sleep(0.2)
        sim = ros_world.giwt(
            "sim",
            "sim",
            "--scene",
            str(tmp_path / "scene.json"),
            "--max-time",
            "8",
            "--record",
            str(tmp_path / "sim.json"),
        )
        assert sim.wait(timeout=600) == 0, ros_world.log("sim")  # the time limit: exit 0
        time.sleep(1.0)
        assert ros_world.interrupt(node) == 0, ros_world.log("node0")
        time.sleep(1.0)
        ros_world.interrupt(team), ros_world.interrupt(cmd)
        assert "shutting down (published a zero Twist)" in ros_world.log("node0")
        twists = [
            (float(r["field.linear.x"]), float(r["field.angular.z"]))
            for r in echo_rows(tmp_path / "cmd.log")
        ]
        assert twists[-1] == (0.0, 0.0) and any(v > 0 for v, _ in twists[-3:-1])
        rows = echo_rows(tmp_path / "team.log")
        assert len(rows) >= 70
        model, _ = load_checkpoint(ckpt)
        lidar = lidar_from_cfg(scene, cfg, backend="fast")
        for row in rows[::20]:
            data = [float(row[f"field.data{k}"]) for k in range(8 + 16)]
            s = unpack_team(data)
            assert s.feature is not None and s.feature.shape == (16,)
            ranges = lidar.scan(s.x, s.y, s.yaw).astype(np.float32).astype(np.float64)
            g = build_graph(
                0,
                np.array([[s.x, s.y]]),
                scene.robots[0].goal,
                ranges[None],
                np.array([s.yaw]),
                np.zeros((1, 1), bool),
                cfg,
            )
            with torch.no_grad():
                want = model.encode(g)[0].numpy()
            assert np.allclose(s.feature, want, atol=1e-5)
        rec = json.loads((tmp_path / "node0.json").read_text())
        assert len(rec["decisions"]) >= 1  # the wall makes a key point: the model decided

    def test_bad_checkpoint_exits_before_subscribing(self, ros_world, tmp_path):
        """A checkpoint for another lidar range: exit 2 naming it, no subscription made.

        The second node's private ROS parameter ``sensor/r_fov`` overrides the conf value:
        a 2.5 m checkpoint is then refused against a 2.0 m lidar.
        """
        ckpt = tiny_checkpoint(tmp_path / "r2.pt", ["sensor.r_fov=2.0"])
        p = ros_world.giwt("node0", "planner", "--ns", "robot0", "--checkpoint", str(ckpt))
        good = tiny_checkpoint(tmp_path / "r25.pt")
        q = ros_world.giwt(
            "node1", "planner", "--ns", "robot1", "--checkpoint", str(good), "_sensor/r_fov:=2.0"
        )
        assert p.wait(timeout=120) == 2 and q.wait(timeout=120) == 2
        # r_fov sets the map size (2.0 m: 81 cells, 2.5 m: 101), which the check names
        assert "trained with map_size=81 but the lidar has sensor.map_size=101" in ros_world.log(
            "node0"
        )
        assert "trained with map_size=101 but the lidar has sensor.map_size=81" in ros_world.log(
            "node1"
        )
        _, subs, _ = ros_world.master.getSystemState()
        assert not any("giwt_planner" in n for _, names in subs for n in names)
