"""Multi-robot simulator and episodes: kinematics, collision checks, tasks,
collision avoidance, determinism, bad input and the CLI.

See docs/design.md#planner-and-rollouts.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from giwt.planner import PolicyError
from giwt.sim import MultiRobotSim, main, run_episode
from giwt.sim import __main__ as cli
from giwt.sim.simulator import integrate_unicycle
from giwt.world import Box, Robot, Scene, generate_scene


def robot(start, goal, yaw=None) -> Robot:
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if yaw is None:
        yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])
    return Robot(start, yaw, goal)


def open_scene(*robots: Robot, obstacles=()) -> Scene:
    return Scene(size=(20.0, 20.0), obstacles=list(obstacles), robots=list(robots))


class TestKinematics:
    """Unicycle limits and exact arc integration."""

    def test_limits(self, cfg):
        """V in [0, v_max], |dv| <= a_max dt, |w| <= w_max."""
        sim = MultiRobotSim(open_scene(robot((5, 5), (9, 5)), robot((5, 8), (9, 8))), cfg)
        v, w = sim.apply_limits(np.array([5.0, -1.0]), np.array([3.0, -3.0]))
        np.testing.assert_allclose(v, [0.05, 0.0])  # 0.5 m/s^2 x 0.1 s from rest
        np.testing.assert_allclose(w, [1.0, -1.0])
        sim.speeds = np.array([0.5, 0.5])
        v, _ = sim.apply_limits(np.array([0.0, 9.0]), np.zeros(2))
        np.testing.assert_allclose(v, [0.45, 0.5])

    def test_limits_are_np_clip(self, cfg):
        """The compiled limits give what the ``np.clip`` chain gives, at ties, zeros and
        NaN too.
        """
        sim = MultiRobotSim(open_scene(*(robot((2 + k, 5), (2 + k, 9)) for k in range(8))), cfg)
        dv = sim.a_max * sim.dt
        sim.speeds = np.array([0.0, 0.0, 0.5, 0.5, 0.2, 0.3, 0.1, 0.4])
        v_cmd = np.array([-0.0, 0.0, 0.5 - dv, np.nan, 0.25, -3.0, 0.1 + dv, 9.0])
        w_cmd = np.array([-0.0, sim.w_max, -sim.w_max, np.nan, 0.3, -7.0, 7.0, 0.0])
        v, w = sim.apply_limits(v_cmd, w_cmd)
        v_ref = np.clip(np.clip(v_cmd, sim.speeds - dv, sim.speeds + dv), 0.0, sim.v_max)
        w_ref = np.clip(w_cmd, -sim.w_max, sim.w_max)
        np.testing.assert_array_equal(v, v_ref)  # NaN where NaN; a tie may differ in the
        np.testing.assert_array_equal(w, w_ref)  # sign of a zero (numpy's own paths do)
        v1, w1 = sim.apply_limits(0.3, -0.2)  # a scalar command holds for every robot
        v8, w8 = sim.apply_limits(np.full(8, 0.3), np.full(8, -0.2))
        assert v1.tobytes() == v8.tobytes() and w1.tobytes() == w8.tobytes()

    def test_step_is_limits_then_arcs(self, cfg):
        """One step: the limited commands, the exact arcs over dt and the odometer, bit for
        bit as the separate steps give them; new speed arrays each step.
        """
        sim = MultiRobotSim(open_scene(robot((5, 5), (9, 5)), robot((5, 8), (9, 9))), cfg)
        sim.speeds = np.array([0.3, 0.45])
        held = sim.speeds
        v_cmd, w_cmd = np.array([0.5, 0.1]), np.array([0.4, -2.0])
        v, w = sim.apply_limits(v_cmd, w_cmd)
        poses, odometer = sim.poses.copy(), sim.odometer.copy()
        integrate_unicycle(poses, v, w, sim.dt)
        sim.step(v_cmd, w_cmd)
        assert sim.poses.tobytes() == poses.tobytes()
        assert sim.odometer.tobytes() == (odometer + v * sim.dt).tobytes()
        assert sim.speeds.tobytes() == v.tobytes() and sim.turn_rates.tobytes() == w.tobytes()
        np.testing.assert_array_equal(held, [0.3, 0.45])

    def test_exact_arcs(self):
        """A quarter turn at v = 0.5, w = 1 ends on the circle of radius 0.5; a full
        turn comes back to the start; w = 0 is a straight line.
        """
        poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, math.pi / 2]])
        steps = 157
        dt = math.pi / 2 / steps  # [s]
        for _ in range(steps):
            integrate_unicycle(poses, np.array([0.5, 0.5, 0.5]), np.array([1.0, -1.0, 0.0]), dt)
        np.testing.assert_allclose(poses[0], [0.5, 0.5, math.pi / 2], atol=1e-9)
        np.testing.assert_allclose(poses[1], [0.5, -0.5, -math.pi / 2], atol=1e-9)
        np.testing.assert_allclose(poses[2], [1.0, 2.0 + 0.5 * math.pi / 2, math.pi / 2], atol=1e-9)
        for _ in range(3 * steps):
            integrate_unicycle(poses[:1], np.array([0.5]), np.array([1.0]), dt)
        np.testing.assert_allclose(poses[0, :2], [0.0, 0.0], atol=1e-9)


class TestCollisionChecks:
    """Every overlap and obstacle contact is counted; nothing is corrected."""

    def test_overlap_counted_once_and_not_corrected(self, cfg):
        """Two robots driven into each other: one event, and nothing pushes them apart."""
        scene = open_scene(robot((5.0, 5.0), (9, 5)), robot((6.0, 5.0), (1, 5)))
        sim = MultiRobotSim(scene, cfg)
        assert sim.collisions == 0
        for _ in range(30):
            sim.step(np.array([0.5, 0.5]), np.zeros(2))
        gap = sim.poses[1, 0] - sim.poses[0, 0]
        assert gap < 0  # they passed through each other: nothing pushed them apart
        assert sim.collisions == 1 and sim.events[0][1:] == ("robot", 0, 1)

    def test_obstacle_contact(self, cfg):
        """Driving into a wall counts an obstacle contact when the clearance drops below radius."""
        scene = open_scene(robot((5.0, 5.0), (9, 5)), obstacles=[Box((6.0, 5.0), (0.2, 2.0))])
        sim = MultiRobotSim(scene, cfg)
        t_hit = None
        for _ in range(40):
            sim.step(np.array([0.5]), np.zeros(1))
            if sim.collisions and t_hit is None:
                t_hit = sim.time
                assert sim.clearances()[0] < 0.2 <= sim.clearances()[0] + 0.05 + 1e-9
        assert sim.collisions == 1 and sim.events[0][1] == "obstacle"


class TestWallThickness:
    """world.wall_thickness is live in the simulator's walls and its lidar."""

    @pytest.mark.parametrize("t", [0.2, 0.5])
    def test_walls_follow_cfg(self, cfg, t):
        """The sim's wall boxes are t thick, and its lidar sees their outer face.

        From 1 m west of the map facing east, the forward beam meets x = -t at 1 - t m.
        """
        cfg.world.wall_thickness = t
        sim = MultiRobotSim(open_scene(robot((-1.0, 10.0), (5.0, 10.0), yaw=0.0)), cfg)
        boxes = sim.geometry[0]
        assert sorted(float(min(b[2], b[3])) for b in boxes) == [t] * 4
        west = boxes[np.argmin(boxes[:, 0])]
        assert west[0] - west[2] / 2 == pytest.approx(-t)
        assert sim.scan()[0, cfg.sensor.beams // 2] == pytest.approx(1.0 - t, abs=1e-9)


class TestEpisode:
    """run_episode: result structure, tasks, determinism."""

    def test_result_structure(self, cfg):
        """Per-robot traces of equal length, JSON-safe dict, decisions with the expert label."""
        scene = open_scene(
            robot((6.0, 10.0), (14.0, 10.0)), obstacles=[Box((10.0, 8.0), (0.3, 14.0))]
        )
        res = run_episode(scene, "left", max_time=100.0, cfg=cfg)
        r = res.robots[0]
        assert r.reached and r.trajectory.shape == (len(r.modes), 3)
        assert r.trajectory[0] == pytest.approx([6.0, 10.0, 0.0])
        assert res.sim_time == pytest.approx(r.time, abs=0.11)
        assert r.path_length == pytest.approx(
            np.hypot(*np.diff(r.trajectory[:, :2], axis=0).T).sum(), rel=1e-3
        )
        d = json.loads(json.dumps(res.to_dict()))
        assert d["robots"][0]["decisions"][0].keys() >= {"time", "pose", "choice", "expert"}
        assert d["robots"][0]["modes"] == r.modes

    def test_task_one_moves_only_the_observed(self, cfg):
        """moving=observed: the other robots stand still (mode I) and serve as teammates."""
        scene = generate_scene("B", "I", 3, cfg)
        res = run_episode(scene, "right", moving="observed", observed=4, max_time=40.0, cfg=cfg)
        for r in res.robots:
            if r.index == 4:
                assert r.moving and r.path_length > 0
            else:
                assert not r.moving and r.path_length == 0.0 and set(r.modes) == {"I"}
                assert np.ptp(r.trajectory, axis=0).max() == 0.0

    def test_deterministic(self, cfg):
        """Same scene, seed and policy: identical results."""
        scene = generate_scene("C", "II", 11, cfg)
        a = run_episode(scene, "random", moving="all", max_time=40.0, seed=3, cfg=cfg).to_dict()
        b = run_episode(scene, "random", moving="all", max_time=40.0, seed=3, cfg=cfg).to_dict()
        a.pop("wall_time"), b.pop("wall_time")
        assert a == b

    def test_pybullet_backend(self, cfg):
        """sensor.backend=pybullet runs the same episode to the goal."""
        scene = open_scene(
            robot((6.0, 10.0), (14.0, 10.0)), obstacles=[Box((10.0, 10.0), (0.3, 4.0))]
        )
        fast = run_episode(scene, "left", max_time=60.0, cfg=cfg)
        cfg.sensor.backend = "pybullet"
        res = run_episode(scene, "left", max_time=60.0, cfg=cfg)
        assert res.robots[0].reached and res.collisions == 0
        assert res.robots[0].path_length == pytest.approx(fast.robots[0].path_length, rel=0.05)

    def test_plot_and_demo(self):
        """The demo reaches its goal and giwt.report draws it headless."""
        import matplotlib

        matplotlib.use("Agg")
        from giwt.report.episode_plot import plot_episode

        res = main()
        assert res.robots[0].reached
        ax = plot_episode(res, Scene(size=(8.0, 8.0)), show=False)
        assert len(ax.lines) >= 2  # the trajectory and the goal


class TestCollisionAvoidance:
    """Priority by index: the lower-priority robot waits; nobody ever overlaps."""

    def test_head_on(self, cfg):
        """Two robots on the same line in opposite directions: robot 1 waits, both arrive."""
        scene = open_scene(robot((4.0, 10.0), (16.0, 10.0)), robot((16.0, 10.0), (4.0, 10.0)))
        res = run_episode(scene, "right", moving="all", max_time=120.0, cfg=cfg)
        assert res.collisions == 0
        assert all(r.reached for r in res.robots)
        assert "W" in res.robots[1].modes and "W" not in res.robots[0].modes

    def test_crossing(self, cfg):
        """Four robots crossing at the centre: no collision, all arrive."""
        scene = open_scene(
            robot((4.0, 10.0), (16.0, 10.0)),
            robot((10.0, 4.0), (10.0, 16.0)),
            robot((16.0, 10.2), (4.0, 10.2)),
            robot((10.2, 16.0), (10.2, 4.0)),
        )
        res = run_episode(scene, "right", moving="all", max_time=150.0, cfg=cfg)
        assert res.collisions == 0 and all(r.reached for r in res.robots)

    @pytest.mark.parametrize("seed", [0, 1])
    def test_random_task2_fast(self, cfg, seed):
        """A minute of two random Task II maps: no overlap, no obstacle contact."""
        res = run_episode(
            generate_scene("ABC"[seed], "II", 500 + seed, cfg),
            "left",
            moving="all",
            max_time=60.0,
            cfg=cfg,
        )
        assert res.collisions == 0, res.collision_events

    @pytest.mark.slow
    def test_random_task2_full(self, cfg):
        """24 whole Task II episodes on random maps A/B/C with right, left and random turns:
        no collision in any; at least 95 % of the robots arrive (a fixed turn policy may
        time out on a long detour).
        """
        reached = total = 0
        for seed in range(24):
            scene = generate_scene("ABC"[seed % 3], "II", 600 + seed, cfg)
            res = run_episode(
                scene, ("right", "left", "random")[seed % 3], moving="all", seed=seed, cfg=cfg
            )
            assert res.collisions == 0, (seed, res.collision_events)
            reached += sum(r.reached for r in res.robots)
            total += len(res.robots)
        assert reached >= 0.95 * total


class TestBadInput:
    """Clear errors for bad input; an unreachable goal is not one."""

    def test_start_inside_obstacle(self, cfg):
        scene = open_scene(robot((5.0, 5.0), (9, 5)), obstacles=[Box((5.0, 5.1), (1.0, 1.0))])
        with pytest.raises(ValueError, match="robot 0: start .* inside an obstacle"):
            run_episode(scene, cfg=cfg)

    def test_goal_outside_map(self, cfg):
        scene = open_scene(robot((5.0, 5.0), (25.0, 5.0)))
        with pytest.raises(ValueError, match="goal .* outside the 20.0 x 20.0 m map"):
            run_episode(scene, cfg=cfg)

    def test_policy_errors(self, cfg):
        scene = open_scene(robot((5.0, 5.0), (9, 5)))
        with pytest.raises(PolicyError, match="unknown policy 'up'"):
            run_episode(scene, "up", cfg=cfg)
        with pytest.raises(PolicyError, match="needs a trained checkpoint"):
            run_episode(scene, "cnn", cfg=cfg)

    def test_arguments(self, cfg):
        scene = open_scene(robot((5.0, 5.0), (9, 5)))
        with pytest.raises(ValueError, match="moving="):
            run_episode(scene, moving="some", cfg=cfg)
        with pytest.raises(ValueError, match="observed="):
            run_episode(scene, observed=3, cfg=cfg)
        with pytest.raises(ValueError, match="max_time="):
            run_episode(scene, max_time=0.0, cfg=cfg)

    def test_unreachable_goal_is_a_result(self, cfg):
        """A goal inside an obstacle: the episode ends with unreachable, no exception."""
        scene = open_scene(
            robot((5.0, 10.0), (10.0, 10.0)), obstacles=[Box((10.0, 10.0), (2.0, 2.0))]
        )
        r = run_episode(scene, "left", max_time=120.0, cfg=cfg).robots[0]
        assert r.unreachable and not r.reached


class TestCli:
    """python -m giwt.sim key=value ..."""

    def test_prints_json(self, tmp_path, capsys):
        path = tmp_path / "scene.json"
        open_scene(
            robot((6.0, 10.0), (14.0, 10.0)), obstacles=[Box((10.0, 10.0), (0.3, 4.0))]
        ).save(path)
        out = tmp_path / "res.json"
        cli.main(
            [
                f"scene={path}",
                "policy=left",
                "max_time=60",
                "traces=false",
                f"out={out}",
                "planner.k=1.0",
            ]
        )
        printed = json.loads(capsys.readouterr().out)
        assert printed["robots"][0]["reached"] and "trajectory" not in printed["robots"][0]
        assert json.loads(out.read_text()) == printed

    def test_bad_arguments(self, tmp_path):
        with pytest.raises(ValueError, match="scene=PATH is required"):
            cli.parse_args(["policy=left"])
        with pytest.raises(ValueError, match="unknown argument 'polcy'"):
            cli.parse_args([f"scene={tmp_path}/s.json", "polcy=left"])
        with pytest.raises(ValueError, match="not key=value"):
            cli.parse_args(["scene"])
