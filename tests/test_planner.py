"""DHbug planner: safe zone by hand, messages, goal fix, modes, arrival, policies.

See docs/design.md#planner-and-rollouts and docs/design.md#key-points-and-labels.
"""

from __future__ import annotations

import math
import re
from itertools import groupby

import numpy as np
import pytest

from giwt.planner import (
    DecisionContext,
    DHBugNode,
    DHBugPlanner,
    GoalObservation,
    LaserScan,
    Odometry,
    PolicyError,
    RandomTurn,
    SafeZone,
    TeammateMessage,
    Twist,
    WorldSnapshot,
    kernels,
    make_policy,
    planner_params,
)
from giwt.planner.node import main as node_main
from giwt.planner.safe_zone import close_points, speed_toward
from giwt.sim import run_episode
from giwt.world import Box, Cylinder, Robot, Scene

BEAMS = 360
ANGLES = -math.pi + 2 * math.pi * np.arange(BEAMS) / BEAMS


def scan_with(points: dict[int, float]) -> np.ndarray:
    """A 360-beam scan with no return except the given {beam index: range}."""
    r = np.full(BEAMS, np.inf)
    for k, d in points.items():
        r[k] = d
    return r


def beam(deg: float) -> int:
    """Index of the beam at ``deg`` degrees from the heading."""
    return int(round((math.radians(deg) + math.pi) / (2 * math.pi / BEAMS))) % BEAMS


def runs(modes: str) -> str:
    """Mode trace without repeats: 'AAABBC' -> 'ABC'."""
    return "".join(k for k, _ in groupby(modes))


def robot(start, goal, yaw=None) -> Robot:
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if yaw is None:
        yaw = math.atan2(goal[1] - start[1], goal[0] - start[0])
    return Robot(start, yaw, goal)


@pytest.fixture(scope="module")
def zone(cfg_global) -> SafeZone:
    return SafeZone.from_cfg(cfg_global)


class TestSafeZone:
    """Eqs. 1-2 against values worked out by hand (d = 0.05, r_safe = 0.3, a_max = 0.5)."""

    def test_constants(self, zone):
        """D = v_max dt, r_safe = r_protect + d, theta_sec = 2 atan(r_protect / d)."""
        assert zone.d == pytest.approx(0.05)
        assert zone.r_safe == pytest.approx(0.30)
        assert zone.theta_sec == pytest.approx(2 * math.atan(5.0))
        assert zone.oa == pytest.approx(0.3 * 5 / math.sqrt(26))
        assert zone.reach == pytest.approx(0.30 + 0.25)

    def test_length(self, zone):
        """L = r_safe inside the sector, r_safe sin(theta_sec/2) / sin|theta| outside."""
        half = 0.5 * zone.theta_sec
        assert zone.length(0.0) == pytest.approx(0.3)
        assert zone.length(half - 1e-6) == pytest.approx(0.3)
        assert zone.length(-(half - 1e-6)) == pytest.approx(0.3)
        assert zone.length(math.pi / 2) == pytest.approx(0.3 * 5 / math.sqrt(26))
        assert zone.length(math.radians(85)) == pytest.approx(
            0.3 * 5 / math.sqrt(26) / math.sin(math.radians(85))
        )
        assert zone.length(half) == pytest.approx(0.3)  # continuous at the sector's edge

    @pytest.mark.parametrize(
        "deg, d, want",
        [
            (0, 0.40, math.sqrt(2 * 0.5 * 0.10)),  # head-on: sqrt(2 a (d - l))
            (0, 0.55, 0.5),  # exactly v_max
            (0, 1.00, 0.5),  # capped at v_max
            (0, 0.30, 0.0),  # d = l
            (0, 0.20, 0.0),  # d < l: inside the safe zone
            (60, 0.35, math.sqrt(2 * 0.5 * 0.05) / 0.5),  # / cos(theta)
            (-60, 0.32, math.sqrt(2 * 0.5 * 0.02) / 0.5),
            (85, 0.2950, 0.0),  # side strip: l = 0.29530
            (120, 0.05, 0.5),  # behind: outside the half-plane
            (90, 0.10, 0.5),  # |theta| < pi/2 strictly
        ],
    )
    def test_speed_one_return(self, zone, deg, d, want):
        """One return at ``deg`` degrees and range ``d``: the hand-computed speed."""
        assert zone.speed(scan_with({beam(deg): d}), ANGLES, 0.0) == pytest.approx(want, abs=1e-12)

    def test_speed_side_strip_value(self, zone):
        """At 85 deg, d = 0.30: sqrt(2 a (0.30 - 0.29530)) / cos 85 = 0.7868."""
        l85 = zone.oa / math.sin(math.radians(85))
        want = math.sqrt(2 * 0.5 * (0.30 - l85)) / math.cos(math.radians(85))
        assert want == pytest.approx(0.7868, abs=1e-4)
        assert zone.speed(scan_with({beam(85): 0.30}), ANGLES, 0.0) == pytest.approx(0.5)
        assert zone.speed(scan_with({beam(85): 0.297}), ANGLES, 0.0) == pytest.approx(
            math.sqrt(2 * 0.5 * (0.297 - l85)) / math.cos(math.radians(85))
        )

    def test_min_over_beams_and_direction(self, zone):
        """The minimum over the half-plane of the candidate direction, not of the heading."""
        r = scan_with({beam(0): 0.40, beam(30): 0.35})
        assert zone.speed(r, ANGLES, 0.0) == pytest.approx(
            min(math.sqrt(0.10), math.sqrt(0.05) / math.cos(math.radians(30)))
        )
        assert zone.speed(r, ANGLES, math.radians(30)) == pytest.approx(
            min(math.sqrt(0.05), math.sqrt(0.10) / math.cos(math.radians(30)))
        )
        assert zone.speed(r, ANGLES, math.radians(180)) == pytest.approx(0.5)
        assert zone.speed(np.full(BEAMS, np.inf), ANGLES, 0.3) == pytest.approx(0.5)

    def test_kernel_matches_numpy_reference(self, zone):
        """The planner's trig-free kernel equals eq. 2 written out in numpy, on random scans."""
        rng = np.random.default_rng(0)
        pc, ps, pd = (np.empty(BEAMS) for _ in range(3))
        for _ in range(40):
            r = np.where(rng.random(BEAMS) < 0.3, rng.uniform(0.1, 0.8, BEAMS), np.inf)
            phi = rng.uniform(-math.pi, math.pi)
            rel = (ANGLES - phi + math.pi) % (2 * math.pi) - math.pi
            half = np.abs(rel) < math.pi / 2 - 1e-9
            ell = np.where(
                np.abs(rel) < zone.theta_sec / 2,
                zone.r_safe,
                zone.oa / np.maximum(np.abs(np.sin(rel)), 1e-300),
            )
            with np.errstate(invalid="ignore"):
                v = np.where(
                    r[half] <= ell[half],
                    0.0,
                    np.sqrt(2 * zone.a_max * np.maximum(r[half] - ell[half], 0))
                    / np.cos(rel[half]),
                )
            want = min(v.min(initial=np.inf), zone.v_max)
            n = close_points(r, np.cos(ANGLES), np.sin(ANGLES), zone.reach, pc, ps, pd)
            got = speed_toward(
                math.cos(phi),
                math.sin(phi),
                pc,
                ps,
                pd,
                n,
                zone.r_safe,
                math.cos(zone.theta_sec / 2),
                zone.oa,
                zone.a_max,
                zone.v_max,
            )
            assert got == pytest.approx(want, abs=1e-9)
            assert zone.speed(r, ANGLES, phi) == pytest.approx(want, abs=1e-9)


class TestMessages:
    """ROS-shaped messages and their conventions."""

    def test_laserscan_rep117(self):
        """NaN and beyond-range read as no return (+inf); -inf (too close) as 0."""
        scan = LaserScan(np.array([1.0, np.nan, -np.inf, 9.0]), -math.pi, math.pi / 2, 0.0, 2.5)
        np.testing.assert_array_equal(scan.clean_ranges(), [1.0, np.inf, 0.0, np.inf])
        np.testing.assert_allclose(scan.angles(), [-math.pi, -math.pi / 2, 0.0, math.pi / 2])

    def test_from_ranges(self):
        """from_ranges gives the project's full-circle convention."""
        scan = LaserScan.from_ranges(np.ones(360), 2.5)
        assert scan.angle_min == -math.pi and scan.angle_increment == pytest.approx(math.pi / 180)

    def test_teammate_state_checked(self):
        """An unknown teammate state is refused."""
        with pytest.raises(ValueError, match="state"):
            TeammateMessage(1, 1.0, 0.0, state="parked")


class TestGoalFix:
    """The leave rule's goal distance, triangulated from bearings (no distance out of view)."""

    def test_two_bearings_give_the_goal(self):
        """Bearings from two points off the goal line intersect at the goal."""
        goal = np.array([7.0, 3.0])
        g_a, g_b = np.zeros((1, 3)), np.zeros((1, 2))
        fix, xy = np.zeros(1, np.int64), np.zeros((1, 2))
        for p in ([0.0, 0.0], [0.0, 1.0]):
            psi = math.atan2(goal[1] - p[1], goal[0] - p[0])
            kernels.update_goal_fix(0, p[0], p[1], psi, np.nan, g_a, g_b, fix, xy, 1e-8)
        assert fix[0] == 1
        np.testing.assert_allclose(xy[0], goal, atol=1e-9)

    def test_collinear_bearings_give_nothing(self):
        """Moving straight at the goal gives no fix; seeing it gives the exact goal."""
        g_a, g_b = np.zeros((1, 3)), np.zeros((1, 2))
        fix, xy = np.zeros(1, np.int64), np.zeros((1, 2))
        for x in (0.0, 1.0, 2.0):
            kernels.update_goal_fix(0, x, 0.0, 0.0, np.nan, g_a, g_b, fix, xy, 1e-8)
        assert fix[0] == 0
        kernels.update_goal_fix(0, 2.0, 0.0, 0.0, 3.0, g_a, g_b, fix, xy, 1e-8)
        assert fix[0] == 2
        np.testing.assert_allclose(xy[0], [5.0, 0.0])


def wall_scene(start, goal, yaw=None, obstacles=None) -> Scene:
    obstacles = obstacles if obstacles is not None else [Box((10.0, 10.0), (0.3, 4.0))]
    return Scene(size=(20.0, 20.0), obstacles=obstacles, robots=[robot(start, goal, yaw)])


class TestModes:
    """The paper's Fig. 2 sequence on a simple scene."""

    @pytest.mark.parametrize("policy, turn, follow", [("left", "C", "E"), ("right", "D", "F")])
    def test_a_b_key_point_turn_follow_a(self, cfg, policy, turn, follow):
        """Facing away from the goal behind a wall: A, B, key point, C/D, E/F, A, B, G."""
        scene = wall_scene((7.0, 10.0), (13.0, 10.3), yaw=math.pi)
        r = run_episode(scene, policy, max_time=80.0, cfg=cfg).robots[0]
        assert r.reached
        assert re.fullmatch(f"AB{turn}{follow}AB?G", runs(r.modes)), runs(r.modes)
        assert len(r.decisions) == 1
        d = r.decisions[0]
        assert d["choice"] == (1 if policy == "left" else -1)
        assert d["pose"][0] == pytest.approx(9.85 - 0.3, abs=0.05)  # stopped at the safe zone
        k = r.modes.index(turn)
        assert r.trajectory[k, :2] == pytest.approx(d["pose"][:2], abs=0.06)

    def test_node_demo_reaches(self):
        """The ROS-shaped node, driven by a plain loop, goes round a wall to its goal."""
        modes = node_main()
        assert modes[-1] == "G"
        assert runs("".join(modes)).startswith("BCE")

    def test_node_waits_for_higher_priority(self, cfg):
        """A higher-priority teammate approaching within the safety distance: wait (v = w = 0);
        once it is beyond the safety distance: go on.
        """
        node = DHBugNode(3, cfg)
        scan = LaserScan.from_ranges(np.full(360, np.inf), 2.5)
        goal, odom = GoalObservation(0.0), Odometry(0.0, 0.0, 0.0, 0.3)
        near = TeammateMessage(1, 0.8, 0.0, vx=-0.4, vy=0.0)
        assert node.step(scan, goal, odom, [near]) == Twist(0.0, 0.0)
        assert node.state == "waiting" and node.mode == "W"
        far = TeammateMessage(1, 2.0, 0.0, vx=-0.4, vy=0.0)
        twist = node.step(scan, goal, odom, [far])
        assert twist.v > 0 and node.mode == "B"

    def test_node_treats_lower_priority_as_obstacle(self, cfg):
        """A lower-priority teammate right ahead is an obstacle: a key point, no waiting."""
        calls = []
        node = DHBugNode(0, cfg, turn_policy=lambda ctx: calls.append(ctx) or 1)
        scan = LaserScan.from_ranges(np.full(360, np.inf), 2.5)
        tw = node.step(
            scan, GoalObservation(0.0), Odometry(), [TeammateMessage(5, 0.45, 0.0, state="waiting")]
        )
        assert node.mode == "C" and tw.v == 0.0 and tw.w > 0
        assert len(calls) == 1 and calls[0].neighbours == (5,)

    def test_disc_horizon_is_its_own_key(self, cfg):
        """planner.disc_horizon sets the teammate-disc horizon; follow_lost_dist stays apart."""
        cfg.planner.disc_horizon = 2.0
        p = planner_params(cfg)
        assert p.disc_horizon == 2.0 and p.follow_lost_dist == cfg.planner.follow_lost_dist

    def test_disc_horizon_limits_the_discs(self, cfg):
        """A static teammate 1.5 m ahead is drawn into the scan only within the horizon."""
        scan = LaserScan.from_ranges(np.full(360, np.inf), 2.5)
        mate = [TeammateMessage(5, 1.5, 0.0, state="static")]
        nearest = {}
        for horizon in (1.0, 2.0):
            cfg.planner.disc_horizon = horizon
            n = DHBugNode(0, cfg)
            n.step(scan, GoalObservation(0.0), Odometry(), mate)
            nearest[horizon] = float(n.planner.state.nearest[0])
        assert np.isinf(nearest[1.0])
        assert nearest[2.0] == pytest.approx(1.5 - cfg.robot.radius, abs=1e-9)

    def test_bad_turn_is_refused(self, cfg):
        """A policy answering anything but +1 / -1 is an error."""
        pl = DHBugPlanner(1, cfg)
        r = scan_with({beam(0): 0.25})[None, :]
        with pytest.raises(ValueError, match="expected one of"):
            pl.step(
                r,
                -math.pi,
                2 * math.pi / BEAMS,
                np.zeros(1),
                np.full(1, np.nan),
                np.zeros((1, 3)),
                np.zeros(1),
                decide=lambda idx: [0],
            )


class TestBroadcastStates:
    """What each robot broadcasts (0 moving, 1 waiting, 2 static), on hand-set states."""

    def test_rules(self, cfg):
        from giwt.planner.kernels import MODE_B, MODE_E, REACHED, UNREACHABLE

        planner = DHBugPlanner(6, cfg)
        st = planner.state
        st.mode[:] = [MODE_B, MODE_B, MODE_E, REACHED, UNREACHABLE, MODE_B]
        st.waiting[:] = [False, True, False, True, False, False]
        planner._out.v[:] = [0.3, 0.3, 0.0, 0.0, 0.0, 0.0]
        speeds = np.array([0.2, 0.2, 0.0, 0.0, 0.0, 0.1])
        # moving; waiting; told to stand and stopped; reached; unreachable; still slowing
        assert planner.broadcast_states().tolist() == [0, 1, 0, 2, 2, 0]
        assert planner.broadcast_states(speeds=speeds).tolist() == [0, 1, 1, 2, 2, 0]
        active = np.array([True, True, True, True, True, False])
        assert planner.broadcast_states(active, speeds).tolist() == [0, 1, 1, 2, 2, 2]


class TestArrival:
    """Hand-built hard scenes: every reachable goal is reached; a sealed one is reported."""

    U_TRAP = [
        Box((10.0, 10.0), (0.3, 4.0)),
        Box((8.5, 11.85), (3.0, 0.3)),
        Box((8.5, 8.15), (3.0, 0.3)),
    ]

    @pytest.mark.parametrize("policy", ["left", "right"])
    def test_u_trap(self, cfg, policy):
        """A U opening toward the robot, the goal behind its bottom (Bug's classic trap)."""
        scene = wall_scene((5.0, 10.0), (14.0, 10.2), obstacles=self.U_TRAP)
        r = run_episode(scene, policy, max_time=120.0, cfg=cfg).robots[0]
        assert r.reached and r.path_length < 25.0

    @pytest.mark.parametrize("policy", ["left", "right"])
    def test_long_wall(self, cfg, policy):
        """A 14 m wall between start and goal, the short way round on one side."""
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=[Box((10.0, 8.0), (0.3, 14.0))])
        res = run_episode(scene, policy, max_time=150.0, cfg=cfg)
        assert res.robots[0].reached and res.collisions == 0

    def test_narrow_gap(self, cfg):
        """A wall across the whole map with one 0.8 m gap off the straight line."""
        gap = (13.6, 14.4)
        obstacles = [
            Box((10.0, gap[0] / 2), (0.3, gap[0])),
            Box((10.0, (20 + gap[1]) / 2), (0.3, 20 - gap[1])),
        ]
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=obstacles)
        res = run_episode(scene, "left", max_time=120.0, cfg=cfg)
        r = res.robots[0]
        assert r.reached and res.collisions == 0
        xs = r.trajectory[:, 0]
        k = np.flatnonzero((xs[:-1] < 10.0) & (xs[1:] >= 10.0))
        assert len(k) == 1 and gap[0] < r.trajectory[k[0], 1] < gap[1]

    def test_gap_on_the_line(self, cfg):
        """A 0.65 m gap right on the way: motion to goal (B) slides through it."""
        obstacles = [Box((10.0, 4.84), (0.3, 9.68)), Box((10.0, 15.16), (0.3, 9.68))]
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=obstacles)
        r = run_episode(scene, "right", max_time=60.0, cfg=cfg).robots[0]
        assert r.reached and r.decisions == []

    def test_sealed_goal_unreachable(self, cfg):
        """A goal inside a closed ring: reported unreachable after one lap, well before 300 s."""
        ring = [
            Cylinder((10 + 2 * math.cos(a), 10 + 2 * math.sin(a)), 0.25)
            for a in np.linspace(0, 2 * math.pi, 36, endpoint=False)
        ]
        scene = wall_scene((4.0, 10.0), (10.0, 10.0), obstacles=ring)
        for policy in ("left", "right"):
            r = run_episode(scene, policy, cfg=cfg).robots[0]
            assert r.unreachable and not r.reached
            assert r.time < 100.0


class TestPolicies:
    """Turn policies: fixed, seeded random, the expert, the models, and bad input."""

    LONG = [Box((10.0, 8.0), (0.3, 14.0))]  # y in [1, 15]: going over the top is shorter

    @pytest.mark.parametrize("flip", [False, True])
    def test_astar_never_loses_to_both(self, cfg, flip):
        """On a long wall the expert picks the short side: never longer than both fixed turns."""
        obstacles = self.LONG if not flip else [Box((10.0, 12.0), (0.3, 14.0))]
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=obstacles)
        length = {
            p: run_episode(scene, p, max_time=150.0, cfg=cfg).robots[0].path_length
            for p in ("left", "right", "astar")
        }
        assert length["astar"] <= max(length["left"], length["right"]) + 1e-9
        assert length["astar"] == pytest.approx(min(length["left"], length["right"]))

    def test_astar_decisions_match_expert(self, cfg):
        """The expert label is recorded at every decision; astar follows it."""
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=self.LONG)
        r = run_episode(scene, "astar", max_time=100.0, cfg=cfg).robots[0]
        assert r.decisions and all(d["choice"] == d["expert"] == 1 for d in r.decisions)

    def test_random_is_seeded(self):
        """Same seed, same coins; both turns occur."""
        ctx = [DecisionContext(0, 0.0, np.zeros(3), np.zeros(4), 0.0, None)] * 64
        a, b = RandomTurn(7).decide_many(ctx), RandomTurn(7).decide_many(ctx)
        np.testing.assert_array_equal(a, b)
        assert set(a.tolist()) == {1, -1}
        assert not np.array_equal(a, RandomTurn(8).decide_many(ctx))

    def test_errors(self, cfg, tmp_path):
        """Unknown policy, model without checkpoint, a file that is not a checkpoint."""
        with pytest.raises(PolicyError, match="unknown policy"):
            make_policy("north", cfg=cfg)
        with pytest.raises(PolicyError, match="needs a trained checkpoint"):
            make_policy("giwt", cfg=cfg)
        bad = tmp_path / "bad.pt"
        bad.write_text("not a checkpoint")
        with pytest.raises(PolicyError, match="giwt"):
            make_policy("giwt", checkpoint=bad, cfg=cfg)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Untrained giwt and cnn checkpoints (small encoders)."""
    import torch

    from giwt.models.build import build_model, model_cfg
    from giwt.train.checkpoint import save_checkpoint

    torch.manual_seed(0)
    out = {}
    for name in ("giwt", "cnn"):
        path = tmp_path_factory.mktemp("ckpt") / f"{name}.pt"
        save_checkpoint(
            path,
            build_model(name, encoder_channels=[4, 8, 8]),
            model_cfg(name, encoder_channels=[4, 8, 8]),
        )
        out[name] = path
    return out


class TestModelPolicy:
    """A checkpoint fed the live star graph, batched over the robots deciding together."""

    def test_mismatched_checkpoint(self, cfg, checkpoints):
        """Policy giwt with a cnn checkpoint is refused with a message naming both."""
        scene = wall_scene((6.0, 10.0), (14.0, 10.0))
        with pytest.raises(PolicyError, match="'cnn'.*'giwt'"):
            run_episode(scene, "giwt", checkpoint=checkpoints["cnn"], cfg=cfg)

    @pytest.mark.parametrize("threads", [1, 2])
    def test_runs_on_trainer_threads(self, cfg, checkpoints, threads):
        """On the CPU the policy's model runs on trainer.threads torch threads, as in
        training: more only spin against the other job of a parallel rollout.
        """
        import torch

        before = torch.get_num_threads()
        try:
            torch.set_num_threads(3)
            cfg.trainer.threads = threads
            cfg.trainer.device = "cpu"
            make_policy("giwt", checkpoint=checkpoints["giwt"], cfg=cfg)
            assert torch.get_num_threads() == threads
        finally:
            torch.set_num_threads(before)

    def test_batch_equals_single_and_model(self, cfg, checkpoints):
        """decide_many over several robots equals one call each and the model's argmax."""
        import torch
        from torch_geometric.data import Batch

        from giwt.data.graph import build_graph
        from giwt.sensing import comm_neighbours, lidar_from_cfg
        from giwt.world import generate_scene

        scene = generate_scene("C", "I", 5, cfg)
        pol = make_policy("giwt", scene, checkpoints["giwt"], cfg=cfg)
        poses = np.array([[*r.start, r.yaw] for r in scene.robots])
        scans = lidar_from_cfg(scene, cfg, backend="fast").scan_many(poses)
        geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
        adj = comm_neighbours(poses[:, :2], geometry, cfg.comm.r_com)
        goals = np.array([r.goal for r in scene.robots])
        world = WorldSnapshot(poses[:, :2], poses[:, 2], scans, adj, goals)
        ctxs = [
            DecisionContext(
                i,
                0.0,
                poses[i],
                scans[i],
                0.0,
                None,
                tuple(np.flatnonzero(adj[i])),
                goals[i],
                world,
            )
            for i in range(6)
        ]
        many = pol.decide_many(ctxs)
        assert many.tolist() == [pol(c) for c in ctxs]
        with torch.no_grad():
            logits = pol.model(
                Batch.from_data_list(
                    [
                        build_graph(i, poses[:, :2], goals[i], scans, poses[:, 2], adj, cfg)
                        for i in range(6)
                    ]
                )
            )
        assert many.tolist() == np.where(logits.argmax(1).numpy() == 0, 1, -1).tolist()

    def test_episode_with_model(self, cfg, checkpoints):
        """A model policy runs a whole episode; its decisions carry the expert label."""
        scene = wall_scene((6.0, 10.0), (14.0, 10.0), obstacles=TestPolicies.LONG)
        r = run_episode(
            scene, "giwt", checkpoint=checkpoints["giwt"], max_time=150.0, cfg=cfg
        ).robots[0]
        assert r.reached and r.decisions
        assert all(d["choice"] in (1, -1) and d["expert"] == 1 for d in r.decisions)


def first_leave(modes: str) -> int:
    """Index of the first pose where following (E/F) hands back to A; len(modes) if none."""
    return next(
        (i for i in range(1, len(modes)) if modes[i] == "A" and modes[i - 1] in "EF"), len(modes)
    )


class TestLeaveRule:
    """``planner.leave_rule=paper``: the paper's leave condition alone (goal on the free side,
    its direction safe), without the distance condition.

    See docs/design.md#planner-and-rollouts.
    """

    SCENES = {
        "wall": ((7.0, 10.0), (13.0, 10.3), math.pi, None),
        "long wall": ((6.0, 10.0), (14.0, 10.0), None, [Box((10.0, 8.0), (0.3, 14.0))]),
    }

    @pytest.mark.parametrize("name", list(SCENES))
    @pytest.mark.parametrize("policy", ["left", "right"])
    def test_paper_rule_leaves_no_later(self, cfg, name, policy):
        """The same path up to the paper rule's first leave, which comes no later than ours:
        its condition is a part of ours."""
        start, goal, yaw, obstacles = self.SCENES[name]
        scene = wall_scene(start, goal, yaw=yaw, obstacles=obstacles)
        ours = run_episode(scene, policy, max_time=150.0, cfg=cfg).robots[0]
        cfg.planner.leave_rule = "paper"
        paper = run_episode(scene, policy, max_time=150.0, cfg=cfg).robots[0]
        k = first_leave(paper.modes)
        assert ours.reached and paper.reached
        assert k <= first_leave(ours.modes) < len(ours.modes)
        assert paper.modes[:k] == ours.modes[:k]
        np.testing.assert_array_equal(paper.trajectory[:k], ours.trajectory[:k])

    @pytest.mark.parametrize("policy", ["left", "right"])
    def test_paper_rule_circles_in_the_u_trap(self, cfg, policy):
        """The reason for the distance condition: alone, the paper's rule leaves the bottom
        of the U toward the goal, meets it again, and circles until the time runs out."""
        cfg.planner.leave_rule = "paper"
        scene = wall_scene((5.0, 10.0), (14.0, 10.2), obstacles=TestArrival.U_TRAP)
        r = run_episode(scene, policy, max_time=120.0, cfg=cfg).robots[0]
        turn, follow = ("C", "E") if policy == "left" else ("D", "F")
        assert not r.reached and not r.unreachable
        assert runs(r.modes).count(f"B{turn}{follow}A") >= 3, runs(r.modes)

    def test_unknown_rule_named(self):
        from giwt.config import ConfigError, compose_cfg

        with pytest.raises(ConfigError, match=r"planner\.leave_rule"):
            compose_cfg(["planner.leave_rule=bug2"])
        assert planner_params(compose_cfg(["planner.leave_rule=paper"])).leave_distance is False
        assert planner_params(compose_cfg([])).leave_distance is True
