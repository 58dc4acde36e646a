"""Tests of the sensing stage: both lidar backends against exact geometry, their agreement,
batching, line of sight, neighbours (docs/design.md#communication-graph), the goal
observation and the 7 x 7 cell grid. The local-map rasteriser is tested in
``test_localmap.py``.

See docs/design.md#sensing.
"""

from __future__ import annotations

import gc
import math

import numpy as np
import pybullet as p
import pytest

from giwt.config import default_cfg
from giwt.sensing import (
    BACKENDS,
    beam_offsets,
    cast_rays,
    cell_index,
    comm_neighbours,
    goal_observation,
    lidar_from_cfg,
    line_of_sight,
    los_matrix,
    main,
    make_lidar,
    random_free_poses,
    scan_team,
    to_frame,
)
from giwt.sensing.lidar.bullet import RAY_BATCH_CAP
from giwt.sensing.raycast import StaticGeometry, prepared_geometry
from giwt.world import Box, Cylinder, Scene, generate_scene

#: Tolerance [m] on exact geometry. The fast caster is exact. Bullet is exact on box faces
#: but 0.4 mm off on a ray that meets a box vertex head-on, and its convex cast on
#: cylinders is off by up to a few millimetres near grazing incidence, so cylinders get
#: The backends' agreement tolerance of 1 cm (docs/design.md#sensing).
TOL = {"fast": 1e-9, "pybullet": 1e-3}
TOL_CIRCLE = {"fast": 1e-9, "pybullet": 1e-2}
ROBOT = (10.0, 10.0)  # [m] far (> r_fov) from the boundary walls
WALLS = float(default_cfg().world.wall_thickness)  # [m] world.wall_thickness


def world_angles(yaw: float, beams: int) -> np.ndarray:
    """Beam k's world angle by the LaserScan convention, wrapped to (-pi, pi]."""
    a = yaw - math.pi + 2 * math.pi * np.arange(beams) / beams
    return np.arctan2(np.sin(a), np.cos(a))


def expected_axis_box(a: np.ndarray) -> np.ndarray:
    """Box x in [11.5, 12.5], y in [9, 11] seen from (10, 10): the face x = 11.5."""
    with np.errstate(divide="ignore"):
        t = 1.5 / np.cos(a)
    hit = (np.cos(a) > 0) & (np.abs(np.tan(a)) <= 1.0 / 1.5)
    return np.where(hit, t, np.inf)


def expected_diamond(a: np.ndarray) -> np.ndarray:
    """Unit square at (12, 10) rotated 45 deg: faces x -+ y = const through the vertex
    (12 - 1/sqrt2, 10); the top and bottom vertices are seen at +-atan2(1/sqrt2, 2).
    """
    h = 1 / math.sqrt(2)
    c0 = 2 - h  # (x - 10) -+ (y - 10) on the near faces
    edge = math.atan2(h, 2.0)
    t = c0 / (np.cos(a) - np.abs(np.sin(a)))
    return np.where(np.abs(a) < edge, t, np.inf)


def expected_circle(a: np.ndarray, d: float = 2.0, r: float = 0.5) -> np.ndarray:
    """Circle of radius r at distance d on the +x axis: near root of the chord."""
    off = d * np.sin(a)  # perpendicular distance of the centre from the ray
    hit = (np.cos(a) > 0) & (np.abs(off) < r)
    t = d * np.cos(a) - np.sqrt(np.maximum(r * r - off * off, 0.0))
    return np.where(hit, t, np.inf)


SHAPES = {
    "axis_box": (Box((12.0, 10.0), (1.0, 2.0), 0.0), expected_axis_box),
    "rotated_box": (Box((12.0, 10.0), (1.0, 1.0), math.pi / 4), expected_diamond),
    "circle": (Cylinder((12.0, 10.0), 0.5), expected_circle),
}


@pytest.fixture(params=list(BACKENDS))
def backend(request):
    """Each lidar backend in turn."""
    return request.param


def close_match(got: np.ndarray, want: np.ndarray, tol: float) -> None:
    """Same +inf pattern, finite values within tol."""
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], rtol=0, atol=tol)


class TestExactCasts:
    """Both backends against hand-computed ray/box and ray/circle intersections."""

    @pytest.mark.parametrize("shape", sorted(SHAPES))
    @pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5])
    def test_shape_ranges(self, backend, shape, yaw):
        """Every beam of a scan matches the analytic range, +inf where it misses."""
        obstacle, expected = SHAPES[shape]
        with make_lidar(
            Scene(obstacles=[obstacle]), backend, 360, 2.5, 0.2, wall_thickness=WALLS
        ) as lidar:
            got = lidar.scan(*ROBOT, yaw)
        want = expected(world_angles(yaw, 360))
        assert np.isfinite(want).sum() > 10 and np.isinf(want).sum() > 200
        close_match(got, want, (TOL_CIRCLE if shape == "circle" else TOL)[backend])

    def test_range_limit(self, backend):
        """A face 2.6 m away is out of a 2.5 m lidar's range and in a 3 m one's."""
        scene = Scene(obstacles=[Box((13.1, 10.0), (1.0, 2.0), 0.0)])
        with make_lidar(scene, backend, 360, 2.5, 0.2, wall_thickness=WALLS) as short:
            assert np.isinf(short.scan(*ROBOT, 0.0)).all()
        with make_lidar(scene, backend, 360, 3.0, 0.2, wall_thickness=WALLS) as long:
            assert long.scan(*ROBOT, math.pi)[0] == pytest.approx(2.6, abs=TOL[backend])

    def test_walls(self, backend):
        """The boundary walls' inner faces lie on the map edges (docs/design.md#world)."""
        with make_lidar(Scene(), backend, 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            ranges = lidar.scan(1.0, 0.5, 0.0)  # beam 90 points at -pi/2, beam 180 at 0
        assert ranges[90] == pytest.approx(0.5, abs=TOL[backend])
        assert ranges[0] == pytest.approx(1.0, abs=TOL[backend])  # beam 0 points at -pi
        assert np.isinf(ranges[180])

    def test_cast_rays(self):
        """cast_rays: per-ray origins and angles, optional maximum range."""
        geometry = Scene(obstacles=[SHAPES["circle"][0]]).geometry(
            walls=False, wall_thickness=WALLS
        )
        a = np.linspace(-0.3, 0.3, 61)
        got = cast_rays(geometry, np.tile(ROBOT, (61, 1)), a)
        close_match(got, expected_circle(a), 1e-12)
        # from (12, 7.5) looking up (+y): circle bottom at y = 9.5, i.e. 2 m away
        assert cast_rays(geometry, [[12.0, 7.5]], [math.pi / 2])[0] == pytest.approx(2.0)
        assert np.isinf(cast_rays(geometry, [[12.0, 7.5]], [math.pi / 2], max_range=1.9)[0])
        assert np.isinf(cast_rays(geometry, [[12.0, 7.5]], [-math.pi / 2])[0])


class TestBeamConvention:
    """LaserScan conventions: beam k points at yaw - pi + 2 pi k / beams.

    See docs/design.md#sensing.
    """

    def test_offsets(self):
        """beam_offsets gives -pi + 2 pi k / beams."""
        np.testing.assert_allclose(beam_offsets(8), -math.pi + np.arange(8) * math.pi / 4)

    def test_attributes(self):
        """angle_min, angle_increment, range_max as in sensor_msgs/LaserScan."""
        with make_lidar(Scene(), "fast", 90, 2.0, 0.2, wall_thickness=WALLS) as lidar:
            assert lidar.beams == 90 and lidar.r_fov == 2.0 and lidar.range_max == 2.0
            assert lidar.angle_min == -math.pi
            assert lidar.angle_increment == pytest.approx(2 * math.pi / 90)

    @pytest.mark.parametrize("k", [0, 37, 180, 299])
    def test_beam_k_direction(self, backend, k):
        """A small disc placed along beam k's direction is seen by beam k only."""
        yaw, beams, d, r = 0.7, 360, 1.5, 0.005
        a = yaw - math.pi + 2 * math.pi * k / beams
        disc = Cylinder((ROBOT[0] + d * math.cos(a), ROBOT[1] + d * math.sin(a)), r)
        with make_lidar(
            Scene(obstacles=[disc]), backend, beams, 2.5, 0.2, wall_thickness=WALLS
        ) as lidar:
            ranges = lidar.scan(*ROBOT, yaw)
        assert np.flatnonzero(np.isfinite(ranges)).tolist() == [k]
        assert ranges[k] == pytest.approx(d - r, abs=TOL_CIRCLE[backend])


class TestBatching:
    """scan_many shapes, extra discs and pybullet's 16,383-ray cap.

    See docs/design.md#tool-pitfalls.
    """

    def test_chunking_over_cap(self):
        """50 scans (18,000 rays, more than one rayTestBatch call) all come back exact."""
        n = 50
        assert n * 360 > RAY_BATCH_CAP
        poses = np.tile([*ROBOT, 0.0], (n, 1))
        want = expected_axis_box(world_angles(0.0, 360))
        scene = Scene(obstacles=[SHAPES["axis_box"][0]])
        with make_lidar(scene, "pybullet", 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            got = lidar.scan_many(poses)
        assert got.shape == (n, 360)
        for row in got:
            close_match(row, want, TOL["pybullet"])

    def test_scan_many_matches_scan(self, backend):
        """Row i of scan_many is scan(pose i)."""
        scene = generate_scene("C", "I", 3, default_cfg())
        poses = random_free_poses(scene, 5, 1, 0.2)
        with make_lidar(scene, backend, 64, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            many = lidar.scan_many(poses)
            for pose, row in zip(poses, many, strict=True):
                np.testing.assert_array_equal(lidar.scan(*pose), row)

    def test_extra_circles(self, backend):
        """Extra discs are drawn for one call; a disc holding the pose is ignored."""
        with make_lidar(Scene(), backend, 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            extra = [[*ROBOT, 0.2], [11.0, 10.0, 0.2]]  # the robot itself, one teammate
            ranges = lidar.scan_many([[*ROBOT, 0.0]], extra_circles=extra)[0]
            assert ranges[180] == pytest.approx(0.8, abs=TOL_CIRCLE[backend])
            assert np.isinf(ranges[:165]).all()  # the teammate spans +-11.5 deg
            assert np.isinf(lidar.scan(*ROBOT, 0.0)).all()  # gone after the call

    def test_scan_team_d4(self, cfg, backend):
        """Teammates appear in the scans only with robots_in_scan.

        See docs/design.md#robots-in-the-scan.
        """
        poses = np.array([[*ROBOT, 0.0], [11.0, 10.0, math.pi]])
        with make_lidar(Scene(), backend, 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            hidden = scan_team(lidar, poses, 0.2, robots_in_scan=False)
            shown = scan_team(lidar, poses, 0.2, robots_in_scan=True)
            default = scan_team(lidar, poses, cfg.robot.radius, cfg.sensor.robots_in_scan)
        assert np.isinf(hidden).all() and np.isinf(default).all()
        # each robot sees the other 0.8 m straight ahead (beam 180), never itself
        np.testing.assert_allclose(shown[:, 180], [0.8, 0.8], atol=TOL_CIRCLE[backend])
        assert np.isinf(shown[:, :165]).all()

    def test_bad_poses(self):
        """Poses of the wrong shape are refused."""
        with make_lidar(Scene(), "fast", 8, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            with pytest.raises(ValueError, match="poses"):
                lidar.scan_many(np.zeros((3, 2)))


class TestBackendsAgree:
    """fast and pybullet agree to 1 cm on at least 99.9 % of beams (docs/design.md#sensing)."""

    @pytest.mark.parametrize("map_type", ["A", "B", "C"])
    def test_random_scenes(self, map_type):
        """Random free poses on generated scenes of each map type."""
        scene = generate_scene(map_type, "I", 11, default_cfg())
        poses = random_free_poses(scene, 60, 2, 0.2)
        with (
            make_lidar(scene, "fast", 360, 2.5, 0.2, wall_thickness=WALLS) as f,
            make_lidar(scene, "pybullet", 360, 2.5, 0.2, wall_thickness=WALLS) as b,
        ):
            rf, rb = f.scan_many(poses), b.scan_many(poses)
        both_inf = np.isinf(rf) & np.isinf(rb)
        both_hit = np.isfinite(rf) & np.isfinite(rb)
        diff = np.abs(np.where(both_hit, rf - np.where(both_hit, rb, 0), 0))
        agree = both_inf | (both_hit & (diff <= 0.01))
        assert both_hit.mean() > 0.1  # the scenes are not empty
        assert agree.mean() >= 0.999


class TestFactory:
    """make_lidar validates its arguments and pybullet clients are independent."""

    @pytest.mark.parametrize(
        "kwargs, field",
        [
            ({"backend": "gazebo"}, "backend='gazebo'"),
            ({"beams": 4}, "beams=4"),
            ({"r_fov": 0.0}, "r_fov=0.0"),
            ({"r_fov": -1.0}, "r_fov=-1.0"),
            ({"height": 1.5}, "height=1.5"),
            ({"wall_thickness": 0.0}, "wall_thickness=0.0"),
            ({"wall_thickness": None}, "needs wall_thickness"),
        ],
    )
    def test_bad_arguments(self, kwargs, field):
        """Bad values raise ValueError naming the field and value."""
        good = {
            "backend": "fast",
            "beams": 360,
            "r_fov": 2.5,
            "height": 0.2,
            "wall_thickness": WALLS,
        }
        with pytest.raises(ValueError, match=field):
            make_lidar(Scene(), **{**good, **kwargs})

    def test_from_config(self, cfg):
        """lidar_from_cfg builds the conf/sensor lidar; backend= picks another registered one."""
        with lidar_from_cfg(Scene(), cfg) as lidar:
            assert (lidar.backend, lidar.beams, lidar.r_fov, lidar.height) == (
                cfg.sensor.backend,
                cfg.sensor.beams,
                cfg.sensor.r_fov,
                cfg.sensor.height,
            )
        with lidar_from_cfg(Scene(), cfg, backend="pybullet") as lidar:
            assert type(lidar) is BACKENDS["pybullet"] and lidar.beams == cfg.sensor.beams

    @pytest.mark.parametrize("t", [0.2, 0.5])
    def test_from_config_wall_thickness(self, cfg, backend, t):
        """world.wall_thickness is live: the outer west wall face x = -t is 1 - t m ahead.

        The pose is 1 m west of the map facing east; beam beams/2 points straight ahead.
        """
        cfg.world.wall_thickness = t
        with lidar_from_cfg(Scene(), cfg, backend=backend) as lidar:
            assert lidar.scan(-1.0, 10.0, 0.0)[lidar.beams // 2] == pytest.approx(
                1.0 - t, abs=TOL[backend]
            )

    def test_tuple_takes_no_thickness(self):
        """A geometry tuple has its walls built: a wall_thickness beside it is refused."""
        geometry = Scene().geometry(wall_thickness=WALLS)
        with pytest.raises(ValueError, match="wall_thickness=0.5"):
            make_lidar(geometry, "fast", 360, 2.5, 0.2, wall_thickness=0.5)
        with (
            make_lidar(geometry, "fast", 360, 2.5, 0.2) as a,
            make_lidar(Scene(), "fast", 360, 2.5, 0.2, wall_thickness=WALLS) as b,
        ):
            np.testing.assert_array_equal(a.scan(-1.0, 10.0, 0.0), b.scan(-1.0, 10.0, 0.0))

    def test_registry_names_the_backends(self):
        """Every registered class reports its own registry name."""
        assert {name: cls.backend for name, cls in BACKENDS.items()} == {
            "fast": "fast",
            "pybullet": "pybullet",
        }

    def test_two_clients_and_close(self):
        """Two pybullet lidars keep their own scenes; close() and GC disconnect them."""
        a = make_lidar(
            Scene(obstacles=[SHAPES["axis_box"][0]]),
            "pybullet",
            360,
            2.5,
            0.2,
            wall_thickness=WALLS,
        )
        b = make_lidar(Scene(), "pybullet", 360, 2.5, 0.2, wall_thickness=WALLS)
        assert a.client != b.client
        assert a.scan(*ROBOT, 0.0)[180] == pytest.approx(1.5, abs=1e-6)
        assert np.isinf(b.scan(*ROBOT, 0.0)).all()
        a.close()
        assert not p.isConnected(physicsClientId=a.client)
        with pytest.raises(RuntimeError, match="closed"):
            a.scan(*ROBOT, 0.0)
        client = b.client
        del b
        gc.collect()
        assert not p.isConnected(physicsClientId=client)


class TestLineOfSight:
    """Segments blocked or not by obstacles and walls."""

    GEOMETRY = Scene(
        obstacles=[Box((10.0, 10.0), (1.0, 1.0), 0.0), Cylinder((14.0, 10.0), 0.5)]
    ).geometry(wall_thickness=WALLS)

    @pytest.mark.parametrize(
        "p_, q, visible",
        [
            ((8.0, 10.0), (12.0, 10.0), False),  # through the box
            ((8.0, 10.6), (12.0, 10.6), True),  # 0.1 m above its top face
            ((8.0, 10.4), (12.0, 10.4), False),
            ((12.0, 10.0), (16.0, 10.0), False),  # through the cylinder
            ((12.0, 10.6), (16.0, 10.6), True),
            ((8.0, 10.0), (9.4, 10.0), True),  # stops short of the box
            ((10.0, 10.0), (8.0, 10.0), False),  # starts inside the box
            ((5.0, 5.0), (5.0, 25.0), False),  # leaves the map through a wall
        ],
    )
    def test_segments(self, p_, q, visible):
        """Known segments, in both directions."""
        assert line_of_sight(self.GEOMETRY, p_, q) is visible
        assert line_of_sight(self.GEOMETRY, q, p_) is visible

    def test_matrix(self):
        """los_matrix: symmetric, diagonal True, pairs beyond max_range False."""
        pos = np.array([[8.0, 10.0], [12.0, 10.0], [8.0, 11.0], [12.0, 11.0], [1.0, 1.0]])
        m = los_matrix(self.GEOMETRY, pos)
        assert (m == m.T).all() and m.diagonal().all()
        assert not m[0, 1] and m[2, 3] and m[0, 2]
        m2 = los_matrix(self.GEOMETRY, pos, max_range=3.0)
        assert m2[0, 2] and not m2[2, 3] and not m2[0, 4]


class TestCommNeighbours:
    """j neighbours i when r_ij < r_com and (if required) in line of sight.

    See docs/design.md#communication-graph.
    """

    GEOMETRY = TestLineOfSight.GEOMETRY

    def test_range_and_los(self):
        """Hand-placed robots: one pair behind the box, one just in range, one out."""
        pos = np.array([[8.0, 10.0], [12.0, 10.0], [8.0, 12.4], [8.0, 7.4]])
        adj = comm_neighbours(pos, self.GEOMETRY, r_com=4.5, require_los=True)
        assert not adj[0, 1]  # blocked by the box
        assert adj[0, 2] and adj[0, 3]  # 2.4 m and 2.6 m apart, both in sight
        adj25 = comm_neighbours(pos, self.GEOMETRY, r_com=2.5)
        assert adj25[0, 2] and not adj25[0, 3]
        free = comm_neighbours(pos, self.GEOMETRY, r_com=4.5, require_los=False)
        assert free[0, 1]

    def test_properties_random(self):
        """Over random robots: symmetric, no self loops, links only below r_com and in sight."""
        scene = generate_scene("C", "II", 5, default_cfg())
        pos = np.array([r.start for r in scene.robots])
        geometry = scene.geometry(wall_thickness=WALLS)
        for r_com in (1.5, 2.5, 4.0):
            adj = comm_neighbours(pos, geometry, r_com)
            d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
            assert (adj == adj.T).all() and not adj.diagonal().any()
            assert (d[adj] < r_com).all()
            for i, j in zip(*np.nonzero(adj), strict=True):
                assert line_of_sight(geometry, pos[i], pos[j])
            loose = comm_neighbours(pos, geometry, r_com, require_los=False)
            np.testing.assert_array_equal(loose, (d < r_com) & ~np.eye(len(pos), dtype=bool))

    @pytest.mark.parametrize("seed", [1, 2])
    def test_is_distance_and_los_matrix(self, seed):
        """The compiled graph equals its definition, r_ij < r_com and los_matrix within
        r_com, on random points (some inside obstacles), for a plain and a static geometry.
        """
        scene = generate_scene("B", "II", seed, default_cfg())
        geometry = scene.geometry(wall_thickness=WALLS)
        rng = np.random.default_rng(seed)
        pos = rng.uniform(0.0, scene.size[0], size=(40, 2))
        off = ~np.eye(len(pos), dtype=bool)
        d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
        for r_com in (1.0, 2.5, 6.0):
            want = (d < r_com) & los_matrix(geometry, pos, max_range=r_com) & off
            for geo in (geometry, StaticGeometry(*geometry)):
                np.testing.assert_array_equal(comm_neighbours(pos, geo, r_com), want)
                np.testing.assert_array_equal(
                    comm_neighbours(pos, geo, r_com, require_los=False), (d < r_com) & off
                )


class TestStaticGeometry:
    """A static scene's geometry prepared once: the same casts, read-only arrays."""

    def test_same_casts_and_read_only(self):
        scene = generate_scene("C", "II", 3, default_cfg())
        plain = scene.geometry(wall_thickness=WALLS)
        static = StaticGeometry(*plain)
        boxes, circles = static
        np.testing.assert_array_equal(boxes, plain[0])
        np.testing.assert_array_equal(circles, plain[1])
        for a in (*static, *prepared_geometry(static)):
            assert not a.flags.writeable
        for got, want in zip(prepared_geometry(static), prepared_geometry(plain), strict=True):
            np.testing.assert_array_equal(got, want)
        rng = np.random.default_rng(0)
        origins = rng.uniform(1.0, 19.0, size=(200, 2))
        angles = rng.uniform(-math.pi, math.pi, size=200)
        np.testing.assert_array_equal(
            cast_rays(static, origins, angles, 2.5), cast_rays(plain, origins, angles, 2.5)
        )
        np.testing.assert_array_equal(
            los_matrix(static, origins[:30]), los_matrix(plain, origins[:30])
        )


class TestGoalObservation:
    """Bearing always known; distance only within r_fov and in line of sight.

    See docs/design.md#sensing.
    """

    GEOMETRY = TestLineOfSight.GEOMETRY

    def test_cases(self):
        """Visible, too far and hidden goals."""
        b, d = goal_observation((8.0, 11.0), (9.0, 12.0), self.GEOMETRY, 2.5)
        assert b == pytest.approx(math.pi / 4) and d == pytest.approx(math.sqrt(2))
        b, d = goal_observation((8.0, 11.0), (8.0, 14.0), self.GEOMETRY, 2.5)
        assert b == pytest.approx(math.pi / 2) and d is None
        b, d = goal_observation((8.0, 10.0), (12.0, 10.0), self.GEOMETRY, 5.0)
        assert b == pytest.approx(0.0) and d is None


class TestCellIndex:
    """The 7 x 7 neighbour-position grid over [-r_fov, r_fov]^2 (docs/design.md#expert-datasets)."""

    def test_centre_and_corners(self):
        """Origin is cell 24, the corners 0 and 48, beyond the grid clips."""
        pts = np.array([[0, 0], [-2.5, -2.5], [2.5, 2.5], [-9, 9], [9, -9]], dtype=float)
        assert cell_index(pts, 2.5).tolist() == [24, 0, 48, 42, 6]

    def test_axes(self):
        """+x (toward the goal) increases the column, +y the row (by 7)."""
        step = 5.0 / 7
        assert cell_index(np.array([step, 0.0]), 2.5) == 25
        assert cell_index(np.array([0.0, step]), 2.5) == 31
        assert cell_index(np.array([-step, -step]), 2.5) == 16

    def test_to_frame(self):
        """In the goal frame the goal lies on +x, a point on its left on +y."""
        origin, goal = np.array([3.0, 4.0]), np.array([3.0, 6.0])
        yaw = math.atan2(*(goal - origin)[::-1])
        np.testing.assert_allclose(to_frame(goal, origin, yaw), [2.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(to_frame([2.0, 4.0], origin, yaw), [0.0, 1.0], atol=1e-12)
        assert cell_index(to_frame([2.0, 4.0], origin, yaw), 2.5) == 31


class TestDemo:
    """The stage demo runs on its tiny scene."""

    def test_main(self):
        """Shapes, one neighbour in sight and one behind the box."""
        out = main(show=False)
        assert out["ranges"].shape == (360,) and out["local_map"].shape == (2, 101, 101)
        assert out["neighbours"].tolist() == [
            [False, True, False],
            [True, False, False],
            [False, False, False],
        ]
        assert out["goal"][1] is None
