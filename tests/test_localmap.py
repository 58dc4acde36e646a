"""Tests of the local-map rasteriser on known geometry and under rotations.

See docs/design.md#sensing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from giwt.config import default_cfg
from giwt.sensing import local_map, local_maps, make_lidar, random_free_poses
from giwt.world import Box, Scene, generate_scene

ROBOT = (10.0, 10.0)  # [m]
HALF = 50  # centre pixel of a 101 x 101 map
WALLS = float(default_cfg().world.wall_thickness)  # [m] world.wall_thickness
#: A wall 1 m east of the robot: its west face is the line x = 11.0.
WALL = Scene(obstacles=[Box((11.1, 10.0), (0.2, 10.0), 0.0)])


def wall_scan(yaw: float = 0.0) -> np.ndarray:
    """The fast lidar's scan of WALL from ROBOT at heading yaw."""
    with make_lidar(WALL, "fast", 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
        return lidar.scan(*ROBOT, yaw)


class TestKnownGeometry:
    """A wall at a known distance lands where the frame conventions say."""

    def test_wall_ahead(self):
        """Wall 1 m ahead (+x): occupied pixels in column 50 + 20, free in front of it."""
        img = local_map(wall_scan(), 0.0, 0.0, 2.5, 101, 0.05)
        occ, free = img[0].astype(bool), img[1].astype(bool)
        rows, cols = np.nonzero(occ)
        assert set(cols.tolist()) == {HALF + 20}
        # the beams that reach the wall within 2.5 m hit |y| <= sqrt(2.5^2 - 1) = 2.29 m
        assert rows.min() >= HALF - 46 and rows.max() <= HALF + 46
        # near the axis (|y| <= 0.5 m) the 1-degree beams hit every 2.2 cm: no gaps
        assert occ[HALF - 10 : HALF + 11, HALF + 20].all()
        assert free[HALF, HALF : HALF + 20].all()  # between robot and wall
        assert not free[HALF, HALF + 21 :].any() and not occ[HALF, HALF + 21 :].any()  # behind
        assert free[HALF, 0] and free[HALF + 50, HALF]  # no return: free up to r_fov
        assert not (occ & free).any()
        assert set(np.unique(img).tolist()) <= {0, 1} and img.dtype == np.uint8

    def test_pixel_geometry(self):
        """A single beam's end point: pixel centre x = (c - 50) res, y = (r - 50) res."""
        ranges = np.full(360, np.inf)
        ranges[180 + 30] = 1.0  # beam 210 points at +30 deg when yaw = 0
        img = local_map(ranges, 0.0, 0.0, 2.5, 101, 0.05)
        (row,), (col,) = np.nonzero(img[0])
        x, y = math.cos(math.radians(30)), math.sin(math.radians(30))
        assert (row, col) == (HALF + round(y / 0.05), HALF + round(x / 0.05))

    def test_far_return_is_no_return(self):
        """A finite range beyond r_fov marks no hit and free space up to r_fov."""
        far = np.full(360, 3.0)
        none = np.full(360, np.inf)
        a = local_map(far, 0.0, 0.0, 2.5, 101, 0.05)
        np.testing.assert_array_equal(a, local_map(none, 0.0, 0.0, 2.5, 101, 0.05))
        assert not a[0].any() and a[1].sum() > 0.7 * math.pi * 50**2

    def test_config_map_is_the_101_cell_5cm_map(self, cfg):
        """conf/sensor's map (r_fov, map_size, map_resolution) is the 101 x 101, 5 cm map."""
        s = cfg.sensor
        img = local_map(wall_scan(), 0.0, 0.0, s.r_fov, s.map_size, s.map_resolution)
        np.testing.assert_array_equal(img, local_map(wall_scan(), 0.0, 0.0, 2.5, 101, 0.05))


class TestFrames:
    """Heading invariance and the goal-frame rotation."""

    @pytest.mark.parametrize("m", [1, 45, 200])
    @pytest.mark.parametrize("frame_yaw", [0.0, 0.8])
    def test_heading_does_not_matter(self, m, frame_yaw):
        """The same world scan taken at another heading gives the same image."""
        scene = generate_scene("C", "I", 4, default_cfg())
        ((x, y, _),) = random_free_poses(scene, 1, 3, 0.2)
        inc = 2 * math.pi / 360
        with make_lidar(scene, "fast", 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            r0, r1 = lidar.scan(x, y, 0.0), lidar.scan(x, y, m * inc)
        np.testing.assert_allclose(r1, np.roll(r0, -m), atol=1e-9)  # the same world rays
        a = local_map(r0, 0.0, frame_yaw, 2.5, 101, 0.05)
        b = local_map(r1, m * inc, frame_yaw, 2.5, 101, 0.05)
        assert a[0].any()
        np.testing.assert_array_equal(a, b)

    def test_frame_rotation(self):
        """Goal to the south (frame_yaw = -pi/2): the east wall is on the goal's left
        (+y_frame), so its pixels move from column 70 to row 70.
        """
        img = local_map(wall_scan(), 0.0, -math.pi / 2, 2.5, 101, 0.05)
        rows, cols = np.nonzero(img[0])
        assert set(rows.tolist()) == {HALF + 20}
        assert img[1][HALF : HALF + 20, HALF].all()

    def test_frame_rotation_matches_transpose(self):
        """A quarter turn of the frame is the image transposed and flipped."""
        scan = wall_scan(0.4)
        a = local_map(scan, 0.4, 0.0, 2.5, 101, 0.05)
        b = local_map(scan, 0.4, -math.pi / 2, 2.5, 101, 0.05)
        # frame point (x, y) of a is (-y, x) of b, so b[i, j] = a[100 - j, i]
        assert a[0].any()
        np.testing.assert_array_equal(b, np.stack([np.fliplr(ch.T) for ch in a]))


class TestBatched:
    """local_maps equals stacked local_map calls."""

    def test_batch(self):
        """Several robots, one shared goal frame, and per-map frames."""
        scene = generate_scene("A", "II", 2, default_cfg())
        poses = random_free_poses(scene, 4, 0, 0.2)
        with make_lidar(scene, "fast", 360, 2.5, 0.2, wall_thickness=WALLS) as lidar:
            scans = lidar.scan_many(poses)
        batch = local_maps(scans, poses[:, 2], 0.3, 2.5, 101, 0.05)
        assert batch.shape == (4, 2, 101, 101) and batch.dtype == np.uint8
        for i in range(4):
            np.testing.assert_array_equal(
                batch[i], local_map(scans[i], poses[i, 2], 0.3, 2.5, 101, 0.05)
            )
        per = local_maps(scans, poses[:, 2], poses[:, 2], 2.5, 101, 0.05)
        np.testing.assert_array_equal(per[1], local_map(scans[1], 0.0, 0.0, 2.5, 101, 0.05))
