"""Expert stage: exact grid shortest paths, key points and turn labels.

See docs/design.md#key-points-and-labels, docs/design.md#key-points and
docs/design.md#expert-label.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from giwt.config import compose_cfg, default_cfg
from giwt.expert import (
    ExpertLabel,
    UnreachableGoalError,
    expert_free_grid,
    expert_label,
    is_key_point,
    label_from_path,
    main,
    shortest_path,
    shortest_path_reference,
    snap_to_free,
    turn_label,
)
from giwt.expert.taut import segment_free
from giwt.world import Box, Cylinder, Scene, generate_scene

CFG = default_cfg()  # the repository's config (tests read, never change it)

IMPLEMENTATIONS = {"numba": shortest_path, "reference": shortest_path_reference}
SQRT2 = math.sqrt(2.0)


# ----------------------------------------------------------------------------- helpers
def assert_valid_path(free, path, start, goal, length):
    """Each step 8-connected, no corner cutting, all cells free, summed cost = length."""
    path = np.asarray(path)
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    assert free[path[:, 0], path[:, 1]].all()
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all()
    total = 0.0
    for (i, j), (di, dj) in zip(path[:-1], steps, strict=True):
        if di and dj:
            assert free[i + di, j] and free[i, j + dj]
            total += SQRT2
        else:
            total += 1.0
    assert total == pytest.approx(length, abs=1e-9)


def dijkstra_lengths(free: np.ndarray, start) -> np.ndarray:
    """Independent oracle: scipy Dijkstra on the explicit MovingAI graph, (H, W) lengths."""
    h, w = free.shape
    rows, cols, costs = [], [], []
    for di, dj in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]:
        for i in range(h):
            for j in range(w):
                ni, nj = i + di, j + dj
                if not (0 <= ni < h and 0 <= nj < w and free[i, j] and free[ni, nj]):
                    continue
                if di and dj and not (free[ni, j] and free[i, nj]):
                    continue
                rows.append(i * w + j)
                cols.append(ni * w + nj)
                costs.append(SQRT2 if di and dj else 1.0)
    graph = coo_matrix((costs, (rows, cols)), shape=(h * w, h * w)).tocsr()
    return dijkstra(graph, indices=start[0] * w + start[1]).reshape(h, w)


def random_grid(rng, h, w, density, blocks=0):
    """Random free grid: salt noise plus optional rectangles (JPS's hard cases)."""
    free = rng.random((h, w)) >= density
    for _ in range(blocks):
        i, j = rng.integers(0, h), rng.integers(0, w)
        free[i : i + rng.integers(1, h // 3 + 2), j : j + rng.integers(1, w // 3 + 2)] = False
    return free


def cast(scene: Scene, x, y, yaw, beams=360, r_max=2.5):
    """Exact analytic lidar for the tests: ray/box slabs and ray/circle roots, walls in."""
    boxes, circles = scene.geometry(wall_thickness=float(CFG.world.wall_thickness))
    ang = yaw - math.pi + 2 * math.pi * np.arange(beams) / beams
    out = np.full(beams, np.inf)
    for k, a in enumerate(ang):
        d = np.array([math.cos(a), math.sin(a)])
        best = np.inf
        for cx, cy, sx, sy, byaw in boxes:
            c, s = math.cos(byaw), math.sin(byaw)
            rot = np.array([[c, s], [-s, c]])
            o, v = rot @ np.array([x - cx, y - cy]), rot @ d
            t0, t1 = -np.inf, np.inf
            for ax, half in ((0, sx / 2), (1, sy / 2)):
                if abs(v[ax]) < 1e-15:
                    if abs(o[ax]) > half:
                        t0, t1 = np.inf, -np.inf
                    continue
                ta, tb = sorted(((-half - o[ax]) / v[ax], (half - o[ax]) / v[ax]))
                t0, t1 = max(t0, ta), min(t1, tb)
            if t0 <= t1 and t0 >= 0:
                best = min(best, t0)
        for cx, cy, r in circles:
            o = np.array([x - cx, y - cy])
            b, cc = o @ d, o @ o - r * r
            disc = b * b - cc
            if cc > 0 and disc >= 0 and -b - math.sqrt(disc) >= 0:
                best = min(best, -b - math.sqrt(disc))
        out[k] = best if best <= r_max else np.inf
    return out


def facing(start, goal):
    """Goal bearing [rad] from start."""
    return math.atan2(goal[1] - start[1], goal[0] - start[0])


def mirror_y(scene: Scene) -> Scene:
    """The scene mirrored about y = H / 2 (left and right swap)."""
    h = scene.size[1]
    obs = [
        Box((o.center[0], h - o.center[1]), o.size, -o.yaw)
        if isinstance(o, Box)
        else Cylinder((o.center[0], h - o.center[1]), o.radius)
        for o in scene.obstacles
    ]
    return Scene(scene.size, scene.map_type, scene.task, scene.seed, obs)


def rotate_90(scene: Scene) -> Scene:
    """The scene turned a quarter turn counter-clockwise about the map centre."""
    w = scene.size[0]
    obs = [
        Box((w - o.center[1], o.center[0]), o.size, o.yaw + math.pi / 2)
        if isinstance(o, Box)
        else Cylinder((w - o.center[1], o.center[0]), o.radius)
        for o in scene.obstacles
    ]
    return Scene(scene.size, scene.map_type, scene.task, scene.seed, obs)


# ----------------------------------------------------------------------------- shortest path
@pytest.mark.parametrize("name", sorted(IMPLEMENTATIONS))
class TestShortestPathContract:
    """Hand-checked cases and the input contract of both implementations."""

    def test_open_grid_lengths(self, name):
        """On an empty grid the length is the octile distance."""
        solve = IMPLEMENTATIONS[name]
        free = np.ones((6, 9), dtype=bool)
        path, length = solve(free, (0, 0), (5, 8))
        assert length == pytest.approx(3 + 5 * SQRT2, abs=1e-12)
        assert_valid_path(free, path, (0, 0), (5, 8), length)
        assert solve(free, (2, 1), (2, 7))[1] == pytest.approx(6.0, abs=1e-12)

    def test_start_equals_goal(self, name):
        """Start == goal gives the one-cell path and length 0."""
        path, length = IMPLEMENTATIONS[name](np.ones((3, 3), bool), (1, 2), (1, 2))
        assert path.tolist() == [[1, 2]] and length == 0.0

    def test_no_corner_cutting(self, name):
        """A diagonal squeeze between two blocked cells is refused (MovingAI rules)."""
        solve = IMPLEMENTATIONS[name]
        free = np.array([[1, 0, 1], [0, 1, 1], [1, 1, 1]], dtype=bool)
        # (0, 0) touches (1, 1) only diagonally between two walls: unreachable
        assert solve(free, (0, 0), (1, 1)) == (None, math.inf)
        # one wall removed: the diagonal is still refused, the detour costs 2
        free[0, 1] = True
        path, length = solve(free, (0, 0), (1, 1))
        assert length == pytest.approx(2.0, abs=1e-12)
        assert_valid_path(free, path, (0, 0), (1, 1), length)

    def test_squeeze_forces_detour(self, name):
        """A one-cell wall gap passed diagonally costs the straight detour."""
        solve = IMPLEMENTATIONS[name]
        free = np.ones((5, 5), bool)
        free[2, :] = False
        free[2, 2] = True  # the only gap
        path, length = solve(free, (1, 1), (3, 3))
        # no diagonal may enter or leave the gap (its row neighbours are walls), so the
        # path is (1,1) -> (1,2) -> (2,2) -> (3,2) -> (3,3): four straight steps
        assert length == pytest.approx(4.0, abs=1e-12)
        assert length == pytest.approx(dijkstra_lengths(free, (1, 1))[3, 3], abs=1e-12)
        assert (2, 2) in {tuple(c) for c in path}
        assert_valid_path(free, path, (1, 1), (3, 3), length)

    def test_unreachable(self, name):
        """A walled-off goal gives (None, inf), never an exception."""
        free = np.ones((7, 7), bool)
        free[:, 3] = False
        assert IMPLEMENTATIONS[name](free, (0, 0), (6, 6)) == (None, math.inf)

    def test_blocked_or_outside(self, name):
        """Blocked or out-of-bounds start/goal give (None, inf)."""
        solve = IMPLEMENTATIONS[name]
        free = np.ones((4, 4), bool)
        free[0, 0] = False
        assert solve(free, (0, 0), (3, 3)) == (None, math.inf)
        assert solve(free, (3, 3), (0, 0)) == (None, math.inf)
        assert solve(free, (4, 0), (3, 3)) == (None, math.inf)
        assert solve(free, (1, 1), (-1, 2)) == (None, math.inf)

    def test_integer_grid_accepted(self, name):
        """A 0/1 integer grid reads as bool."""
        path, length = IMPLEMENTATIONS[name](np.ones((3, 4), dtype=np.int64), (0, 0), (2, 3))
        assert length == pytest.approx(1 + 2 * SQRT2)

    @pytest.mark.parametrize(
        "free, start, goal, arg",
        [
            (np.ones((3, 3, 2), bool), (0, 0), (1, 1), "free"),
            (np.ones(9, bool), (0, 0), (1, 1), "free"),
            (np.full((3, 3), "x"), (0, 0), (1, 1), "free"),
            (np.full((3, 3), 2), (0, 0), (1, 1), "free"),
            (np.ones((3, 3), bool), (0, 0, 0), (1, 1), "start"),
            (np.ones((3, 3), bool), (0.5, 0), (1, 1), "start"),
            (np.ones((3, 3), bool), (0, 0), [1], "goal"),
            (np.ones((3, 3), bool), (0, 0), ("a", "b"), "goal"),
        ],
    )
    def test_bad_input_names_argument(self, name, free, start, goal, arg):
        """Malformed input raises ValueError naming the argument."""
        with pytest.raises(ValueError, match=arg):
            IMPLEMENTATIONS[name](free, start, goal)


class TestShortestPathOracle:
    """Both implementations against an independent Dijkstra, and invariances."""

    @pytest.mark.parametrize("seed", range(6))
    def test_against_scipy_dijkstra(self, seed):
        """Lengths to many goals equal scipy's Dijkstra on the explicit graph."""
        rng = np.random.default_rng(seed)
        h, w = rng.integers(8, 28, size=2)
        free = random_grid(rng, h, w, rng.uniform(0.0, 0.35), blocks=int(rng.integers(0, 6)))
        cells = np.argwhere(free)
        start = tuple(cells[rng.integers(len(cells))])
        truth = dijkstra_lengths(free, start)
        for goal in cells[rng.integers(len(cells), size=25)]:
            goal = tuple(goal)
            for solve in IMPLEMENTATIONS.values():
                path, length = solve(free, start, goal)
                if np.isinf(truth[goal]):
                    assert (path, length) == (None, math.inf)
                else:
                    assert length == pytest.approx(truth[goal], abs=1e-9)
                    assert_valid_path(free, path, start, goal, length)

    def test_random_grids_match_reference(self):
        """On 300 random grids (noise and rectangles) the numba lengths equal the reference."""
        rng = np.random.default_rng(123)
        for _ in range(300):
            h, w = rng.integers(2, 40, size=2)
            free = random_grid(rng, h, w, rng.uniform(0.0, 0.5), blocks=int(rng.integers(0, 8)))
            cells = np.argwhere(free)
            if len(cells) < 2:
                continue
            a, b = (tuple(c) for c in cells[rng.integers(len(cells), size=2)])
            path, length = shortest_path(free, a, b)
            assert length == pytest.approx(shortest_path_reference(free, a, b)[1], abs=1e-9)
            if path is not None:
                assert_valid_path(free, path, a, b, length)

    def test_symmetries(self):
        """Flipping or transposing the grid (with the queries) keeps every length."""
        rng = np.random.default_rng(7)
        free = random_grid(rng, 60, 45, 0.2, blocks=6)
        cells = np.argwhere(free)
        h, w = free.shape
        for a, b in cells[rng.integers(len(cells), size=(10, 2))]:
            base = shortest_path(free, a, b)[1]
            flips = [
                (free[::-1], (h - 1 - a[0], a[1]), (h - 1 - b[0], b[1])),
                (free[:, ::-1], (a[0], w - 1 - a[1]), (b[0], w - 1 - b[1])),
                (free.T, (a[1], a[0]), (b[1], b[0])),
                (free, b, a),
            ]
            for grid, s, g in flips:
                assert shortest_path(grid, s, g)[1] == pytest.approx(base, abs=1e-9)

    def test_scene_grid_matches_reference(self):
        """On a generated 400 x 400 inflated scene grid, far queries agree with the reference."""
        free = expert_free_grid(generate_scene("C", "I", 3, CFG, count=1), CFG)
        rng = np.random.default_rng(0)
        cells = np.argwhere(free)
        for a, b in cells[rng.integers(len(cells), size=(3, 2))]:
            path, length = shortest_path(free, a, b)
            assert length == pytest.approx(shortest_path_reference(free, a, b)[1], abs=1e-9)
            if path is not None:
                assert_valid_path(free, path, a, b, length)

    def test_repeated_queries_independent(self):
        """Reusing the kernel's work arrays never leaks state between queries."""
        rng = np.random.default_rng(5)
        grids = [random_grid(rng, 30, 30, 0.25, blocks=3) for _ in range(3)]
        queries = []
        for free in grids:
            cells = np.argwhere(free)
            for a, b in cells[rng.integers(len(cells), size=(5, 2))]:
                queries.append((free, tuple(a), tuple(b)))
        first = [shortest_path(*q)[1] for q in queries]
        again = [shortest_path(*q)[1] for q in queries[::-1]][::-1]
        assert first == again


# ----------------------------------------------------------------------------- key points
class TestKeyPointSynthetic:
    """is_key_point on hand-made scans (hand-computed geometry)."""

    BEAMS = 360

    def scan(self, hits):
        """Ranges with the given {beam: range} returns, +inf elsewhere."""
        r = np.full(self.BEAMS, np.inf)
        for k, v in hits.items():
            r[k] = v
        return r

    def test_straight_ahead(self):
        """Beam 180 points straight ahead (yaw - pi + pi): a 1 m return blocks."""
        pos, goal = (5.0, 5.0), (10.0, 5.0)
        assert is_key_point(self.scan({180: 1.0}), 0.0, pos, goal, 0.25, 1.5)
        assert not is_key_point(self.scan({180: 1.6}), 0.0, pos, goal, 0.25, 1.5)
        assert not is_key_point(self.scan({}), 0.0, pos, goal, 0.25, 1.5)

    def test_behind_is_ignored(self):
        """A return straight behind (beam 0) is not ahead."""
        assert not is_key_point(self.scan({0: 0.5}), 0.0, (5, 5), (10, 5), 0.25, 1.5)

    def test_corridor_half_width(self):
        """A hit at lateral 1 sin(theta) counts only when it is within r_protect."""
        # beam 180 + k points k degrees left of the heading
        pos, goal = (5.0, 5.0), (10.0, 5.0)
        k_in = 14  # sin(14 deg) * 1.0 = 0.242 m
        k_out = 15  # sin(15 deg) * 1.0 = 0.259 m
        assert is_key_point(self.scan({180 + k_in: 1.0}), 0.0, pos, goal, 0.25, 1.5)
        assert not is_key_point(self.scan({180 + k_out: 1.0}), 0.0, pos, goal, 0.25, 1.5)
        assert not is_key_point(self.scan({180 - k_out: 1.0}), 0.0, pos, goal, 0.25, 1.5)

    def test_goal_before_obstacle(self):
        """A goal nearer than the obstacle is not blocked."""
        scan = self.scan({180: 1.2})
        assert not is_key_point(scan, 0.0, (5.0, 5.0), (5.9, 5.0), 0.25, 1.5)
        assert is_key_point(scan, 0.0, (5.0, 5.0), (6.3, 5.0), 0.25, 1.5)

    def test_heading_rotation(self):
        """The same scan taken facing a goal in any direction gives the same answer."""
        for yaw in np.linspace(-3.0, 3.0, 7):
            goal = (5 + 3 * math.cos(yaw), 5 + 3 * math.sin(yaw))
            assert is_key_point(self.scan({180: 1.0}), yaw, (5.0, 5.0), goal, 0.25, 1.5)
            assert not is_key_point(self.scan({200: 1.0}), yaw, (5.0, 5.0), goal, 0.25, 1.5)

    def test_defaults_from_config(self):
        """r_protect and key_dist default to robot.r_protect and expert.key_dist."""
        cfg = default_cfg()
        r = cfg.expert.key_dist
        pos, goal = (5.0, 5.0), (10.0, 5.0)
        assert is_key_point(
            self.scan({180: r - 0.01}), 0.0, pos, goal, CFG.robot.r_protect, CFG.expert.key_dist
        )
        assert not is_key_point(
            self.scan({180: r + 0.01}), 0.0, pos, goal, CFG.robot.r_protect, CFG.expert.key_dist
        )

    def test_bad_scan(self):
        """A scan that is not 1-D is refused, naming ranges."""
        with pytest.raises(ValueError, match="ranges"):
            is_key_point(
                np.ones((2, 3)), 0.0, (0, 0), (1, 1), CFG.robot.r_protect, CFG.expert.key_dist
            )


class TestKeyPointScenes:
    """is_key_point on hand-built scenes scanned by an exact analytic caster."""

    POS, GOAL = (5.0, 10.0), (15.0, 10.0)

    def key(self, obstacles, pos=POS, goal=GOAL):
        scene = Scene(obstacles=obstacles)
        yaw = facing(pos, goal)
        return is_key_point(cast(scene, pos[0], pos[1], yaw), yaw, pos, goal, 0.25, 1.5)

    def test_box_ahead(self):
        """A box face 1 m ahead blocks; 1.8 m ahead does not."""
        assert self.key([Box((6.2, 10.0), (0.4, 2.0))])
        assert not self.key([Box((7.0, 10.0), (0.4, 2.0))])

    def test_box_beside(self):
        """A box whose edge is 0.2 m off the line blocks; 0.3 m off does not."""
        assert self.key([Box((6.2, 10.2 + 1.0), (0.4, 2.0))])
        assert not self.key([Box((6.2, 10.3 + 1.0), (0.4, 2.0))])
        assert not self.key([Box((6.2, 9.7 - 1.0), (0.4, 2.0))])

    def test_cylinder_ahead(self):
        """A cylinder 1 m ahead blocks; the same cylinder 0.8 m to the side does not."""
        assert self.key([Cylinder((6.5, 10.0), 0.5)])
        assert not self.key([Cylinder((6.5, 11.3), 0.5)])

    def test_goal_in_front_of_obstacle(self):
        """With the goal short of the box the way is not blocked."""
        assert not self.key([Box((6.2, 10.0), (0.4, 2.0))], goal=(5.8, 10.0))

    def test_diagonal_heading(self):
        """The same geometry turned by 40 degrees is still a key point."""
        a = math.radians(40)
        pos = (5.0, 5.0)
        goal = (pos[0] + 8 * math.cos(a), pos[1] + 8 * math.sin(a))
        centre = (pos[0] + 1.2 * math.cos(a), pos[1] + 1.2 * math.sin(a))
        assert self.key([Box(centre, (0.4, 2.0), a)], pos, goal)
        centre = (
            pos[0] + 1.2 * math.cos(a) - 1.4 * math.sin(a),
            pos[1] + 1.2 * math.sin(a) + 1.4 * math.cos(a),
        )
        assert not self.key([Box(centre, (0.4, 2.0), a)], pos, goal)

    def test_matches_fast_lidar(self, cfg):
        """With the sensing stage's fast lidar the answers equal the exact caster's."""
        sensing = pytest.importorskip("giwt.sensing")
        scene = generate_scene("C", "I", 11, cfg)
        with sensing.lidar_from_cfg(scene, cfg, backend="fast") as lidar:
            for r in scene.robots:
                yaw = facing(r.start, r.goal)
                exact = is_key_point(
                    cast(scene, *r.start, yaw),
                    yaw,
                    r.start,
                    r.goal,
                    CFG.robot.r_protect,
                    CFG.expert.key_dist,
                )
                fast = is_key_point(
                    lidar.scan(*r.start, yaw),
                    yaw,
                    r.start,
                    r.goal,
                    CFG.robot.r_protect,
                    CFG.expert.key_dist,
                )
                assert exact == fast


# ----------------------------------------------------------------------------- labels
class TestLabelScenes:
    """Turn labels on hand-built scenes with a known answer, and their symmetries."""

    START, GOAL = (7.0, 10.0), (13.0, 10.0)

    @staticmethod
    def wall(y0, y1):
        """A 0.4 m wall across the way at x = 10 m spanning y in [y0, y1]."""
        return Box((10.0, (y0 + y1) / 2), (0.4, y1 - y0))

    def test_opening_left(self):
        """Wall from the bottom edge to y = 14: the gap is on the left, label +1."""
        scene = Scene(obstacles=[self.wall(0.0, 14.0)])
        assert turn_label(scene, self.START, self.GOAL, cfg=CFG) == 1

    def test_opening_right(self):
        """Wall from y = 6 to the top edge: the gap is on the right, label -1."""
        scene = Scene(obstacles=[self.wall(6.0, 20.0)])
        assert turn_label(scene, self.START, self.GOAL, cfg=CFG) == -1

    def test_short_side_wins(self):
        """A block off-centre: the path takes the shorter side."""
        scene = Scene(obstacles=[Box((10.0, 10.6), (0.5, 4.0))])  # y in [8.6, 12.6]
        assert turn_label(scene, self.START, self.GOAL, cfg=CFG) == -1

    @pytest.mark.parametrize(
        "obstacles",
        [
            [Box((10.0, 7.0), (0.4, 14.0))],
            [Box((10.0, 10.6), (0.5, 4.0))],
            [Box((10.0, 10.5), (0.6, 3.0), 0.4), Cylinder((12.0, 8.0), 0.8)],
            [Cylinder((10.0, 10.7), 1.5)],
        ],
    )
    def test_mirror_flips_label(self, obstacles):
        """Mirroring the scene about the start-goal line flips the label."""
        scene = Scene(obstacles=obstacles)
        label = turn_label(scene, self.START, self.GOAL, cfg=CFG)
        assert turn_label(mirror_y(scene), self.START, self.GOAL, cfg=CFG) == -label

    def test_rotation_keeps_label(self):
        """A quarter turn of scene, start and goal keeps the label and the length."""
        scene = Scene(obstacles=[Box((10.0, 10.6), (0.5, 4.0)), Cylinder((8.0, 13.0), 1.0)])
        a = expert_label(scene, self.START, self.GOAL, cfg=CFG)
        rot = lambda p: (20.0 - p[1], p[0])  # noqa: E731
        b = expert_label(rotate_90(scene), rot(self.START), rot(self.GOAL), cfg=CFG)
        assert b.label == a.label
        assert b.length_m == pytest.approx(a.length_m, abs=0.05)

    def test_label_grid_frame(self):
        """A slanted goal line: the wall's gap side is found for both label paths."""
        start, goal = (6.0, 8.0), (14.0, 12.0)  # goal line at about 26.6 degrees
        scene = Scene(obstacles=[Box((10.0, 7.0), (0.4, 14.0))])  # gap above y = 14: left
        for mode in ("taut", "grid"):
            cfg = compose_cfg([f"expert.label_path={mode}"])
            assert turn_label(scene, start, goal, cfg=cfg) == 1
            assert turn_label(mirror_y(scene), (6.0, 12.0), (14.0, 8.0), cfg=cfg) == -1


class TestExpertLabel:
    """ExpertLabel fields, reuse of the free grid, snapping and unreachable goals."""

    START, GOAL = (7.0, 10.0), (13.0, 10.0)

    def test_fields(self):
        """Label, length in metres and a path from near start to near goal."""
        scene = Scene(obstacles=[Box((10.0, 7.0), (0.4, 14.0))])
        out = expert_label(scene, self.START, self.GOAL, cfg=CFG)
        assert isinstance(out, ExpertLabel) and out.label == 1
        res = default_cfg().world.resolution
        assert np.linalg.norm(out.path_xy[0] - self.START) <= res
        assert np.linalg.norm(out.path_xy[-1] - self.GOAL) <= res
        seg = np.linalg.norm(np.diff(out.path_xy, axis=0), axis=1)
        assert out.length_m == pytest.approx(seg.sum(), abs=1e-9)
        # around the wall's end at y = 14 + r_protect: at least the two straight legs;
        # at most the octile length (<= 1.0824 x Euclidean) of the free polyline
        # (7, 10) -> (9.5, 14.3) -> (10.5, 14.3) -> (13, 10), plus a cell of rounding
        lower = 2 * math.hypot(3.0, 4.0 + default_cfg().robot.r_protect)
        upper = (2 * math.hypot(2.5, 4.3) + 1.0) * (math.sqrt(4 - 2 * SQRT2)) + 2 * res
        assert lower < out.length_m < upper

    def test_free_grid_reuse(self):
        """Passing the scene's inflated free grid gives the same answer."""
        scene = Scene(obstacles=[Box((10.0, 10.6), (0.5, 4.0))])
        free = expert_free_grid(scene, CFG)
        a, b = (
            expert_label(scene, self.START, self.GOAL, cfg=CFG),
            expert_label(scene, self.START, self.GOAL, free=free, cfg=CFG),
        )
        assert a.label == b.label and a.length_m == b.length_m
        assert np.array_equal(a.path_xy, b.path_xy)

    def test_free_shape_mismatch(self):
        """A free grid of the wrong shape is refused, naming free."""
        with pytest.raises(ValueError, match="free"):
            expert_label(Scene(), self.START, self.GOAL, free=np.ones((10, 10), bool), cfg=CFG)

    def test_unreachable(self):
        """A goal inside a closed ring: label 0 / inf / None, and turn_label raises."""
        ring = [
            Box((13.0, 11.5), (3.4, 0.4)),
            Box((13.0, 8.5), (3.4, 0.4)),
            Box((11.5, 10.0), (0.4, 3.4)),
            Box((14.5, 10.0), (0.4, 3.4)),
        ]
        scene = Scene(obstacles=ring)
        out = expert_label(scene, self.START, self.GOAL, cfg=CFG)
        assert (out.label, out.length_m, out.path_xy) == (0, math.inf, None)
        with pytest.raises(UnreachableGoalError, match=r"13\.0.*7\.0") as err:
            turn_label(scene, self.START, self.GOAL, cfg=CFG)
        assert isinstance(err.value, ValueError)

    def test_start_inside_band_snaps(self):
        """A start 0.24 m from a wall (cell inside the inflated band) still gets a label."""
        scene = Scene(obstacles=[Box((10.0, 7.0), (0.4, 14.0))])
        start = (10.2 + 0.24, 10.0)  # just right of the wall
        free = expert_free_grid(scene, CFG)
        res = default_cfg().world.resolution
        i, j = int(start[1] // res), int(start[0] // res)
        assert not free[i, j]  # the robot's own cell is blocked
        out = expert_label(scene, start, (16.0, 10.0), free=free, cfg=CFG)
        assert out.label != 0 and np.isfinite(out.length_m)

    def test_start_deep_inside_obstacle(self):
        """A start far inside an obstacle has no free cell nearby: label 0."""
        scene = Scene(obstacles=[Box((10.0, 10.0), (2.0, 2.0))])
        assert expert_label(scene, (10.0, 10.0), (15.0, 10.0), cfg=CFG).label == 0

    def test_start_equals_goal(self):
        """Start and goal at the same point have no goal frame: ValueError."""
        with pytest.raises(ValueError, match="coincide"):
            expert_label(Scene(), (5.0, 5.0), (5.0, 5.0), cfg=CFG)

    def test_random_scenes(self):
        """Every robot of generated scenes gets +1/-1 and a length at least the distance."""
        for map_type in "AB":
            scene = generate_scene(map_type, "I", 21, CFG, count=4)
            free = expert_free_grid(scene, CFG)
            for r in scene.robots:
                out = expert_label(scene, r.start, r.goal, free=free, cfg=CFG)
                assert out.label in (1, -1)
                assert out.length_m >= math.dist(r.start, r.goal) - 0.1


class TestLabelRule:
    """label_from_path and snap_to_free on hand-made inputs (docs/design.md#expert-label)."""

    def test_first_point_beyond(self):
        """The point just past label_dist decides, not later ones."""
        path = np.array([[0, 0], [0.5, 0.0], [1.2, 0.3], [2.0, -2.0], [5, 0]])
        assert label_from_path(path, (0, 0), (5, 0), 1.0, 1) == 1
        path[2, 1] = -0.3
        assert label_from_path(path, (0, 0), (5, 0), 1.0, 1) == -1

    def test_zero_offset_uses_next(self):
        """A zero offset at the first point beyond label_dist defers to the next one."""
        path = np.array([[0, 0], [1.5, 0.0], [1.6, 0.0], [2.0, -0.5], [5, 0]])
        assert label_from_path(path, (0, 0), (5, 0), 1.0, 1) == -1

    def test_straight_path(self):
        """A path on the line takes the configured straight label."""
        path = np.array([[0, 0], [2.0, 0.0], [5.0, 0.0]])
        assert label_from_path(path, (0, 0), (5, 0), 1.0, 1) == 1
        assert label_from_path(path, (0, 0), (5, 0), 1.0, -1) == -1

    def test_goal_frame_rotation(self):
        """Offsets are measured in the goal frame (+y left of start -> goal)."""
        path = np.array([[0, 0], [0.0, 1.5], [0.0, 5.0]])  # straight north
        assert label_from_path(path, (0, 0), (5, 5), 1.0, 1) == 1  # north-east goal: left
        assert label_from_path(path, (0, 0), (-5, 5), 1.0, 1) == -1  # north-west: right

    def test_snap(self):
        """A blocked cell snaps to the nearest free cell within the limit, else None."""
        free = np.zeros((10, 10), bool)
        free[2, 7] = True
        assert snap_to_free(free, (0.375, 0.225), 0.05, 3) == (2, 7)  # cell (4, 7)
        assert snap_to_free(free, (0.375, 0.325), 0.05, 3) is None  # cell (6, 7): 4 away
        free[6, 7] = True
        assert snap_to_free(free, (0.375, 0.325), 0.05, 3) == (6, 7)

    def test_segment_free(self):
        """Line of sight: blocked cells and diagonal corner squeezes stop it."""
        free = np.ones((5, 5), bool)
        assert segment_free(free, 0.5, 0.5, 4.5, 4.5)
        free[2, 2] = False
        assert not segment_free(free, 0.5, 0.5, 4.5, 4.5)
        free[2, 2] = True
        free[1, 2] = False
        free[2, 1] = False
        assert not segment_free(free, 1.5, 1.5, 2.5, 2.5)  # through the corner between
        assert segment_free(free, 0.5, 0.5, 0.5, 4.5)


class TestDemo:
    """The stage demo."""

    def test_main(self):
        """The demo robot is at a key point and turns left."""
        pytest.importorskip("giwt.sensing")
        out = main(show=False)
        assert out["key_point"] is True and out["label"] == 1
        assert out["length_m"] > 4.0
