"""World stage: scene format, generation invariants, occupancy grid on known geometry."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from giwt.config import default_cfg
from giwt.world import (
    Box,
    Cylinder,
    Robot,
    Scene,
    SceneFormatError,
    generate_scene,
    occupancy_grid,
    world_to_cell,
)
from giwt.world.generate import free_components

CFG = default_cfg()


def _one_box_scene() -> Scene:
    return Scene(
        obstacles=[Box((10.0, 10.0), (2.0, 1.0), 0.0)],
        robots=[Robot(np.array([5.0, 5.0]), 0.0, np.array([15.0, 15.0]))],
    )


class TestSceneFormat:
    """The giwt-scene/1 JSON format round-trips and refuses malformed fields by name."""

    def test_round_trip(self, tmp_path):
        """Save -> load gives the same dict; from_dict(to_dict()) is the identity."""
        scene = generate_scene("C", "I", 11, CFG)
        path = tmp_path / "s.json"
        scene.save(path)
        again = Scene.load(path)
        assert again.to_dict() == scene.to_dict()
        assert Scene.from_dict(scene.to_dict()).to_dict() == scene.to_dict()
        assert len(again.robots) == 15 and again.robots[0].start.shape == (2,)

    @pytest.mark.parametrize(
        "mutate, field",
        [
            (lambda d: d.pop("obstacles"), "obstacles"),
            (lambda d: d.update(format="x"), "format"),
            (lambda d: d.update(map_type="D"), "map_type"),
            (
                lambda d: d["obstacles"][0].update(radius=-1.0, type="cylinder"),
                "obstacles[0].radius",
            ),
            (lambda d: d["obstacles"][0].update(type="cone"), "obstacles[0].type"),
            (lambda d: d["robots"][0].update(start=[1.0]), "robots[0].start"),
            (lambda d: d["robots"][0].pop("goal"), "robots[0].goal"),
            (lambda d: d["obstacles"][0].update(size=[1.0, "a"]), "obstacles[0].size"),
        ],
    )
    def test_malformed_field_named(self, tmp_path, mutate, field):
        """Every malformed field is refused with a message naming it and the file."""
        d = _one_box_scene().to_dict()
        mutate(d)
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(d))
        with pytest.raises(SceneFormatError, match=re.escape(field)) as info:
            Scene.load(path)
        assert str(path) in str(info.value)

    def test_not_json(self, tmp_path):
        """A file that is not JSON names the file."""
        path = tmp_path / "x.json"
        path.write_text("{nope")
        with pytest.raises(SceneFormatError, match="not valid JSON"):
            Scene.load(path)

    def test_save_is_atomic(self, tmp_path, monkeypatch):
        """A failing write leaves the old file intact and no temporary file behind."""
        path = tmp_path / "s.json"
        _one_box_scene().save(path)
        before = path.read_bytes()
        bad = _one_box_scene()
        bad.robots[0].yaw = object()  # not JSON serialisable -> write fails midway
        with pytest.raises(TypeError):
            bad.save(path)
        assert path.read_bytes() == before
        assert [p.name for p in tmp_path.iterdir()] == ["s.json"]


class TestGeneration:
    """Generated scenes follow the world rules (docs/design.md#world) over seeded random draws."""

    @pytest.mark.parametrize("map_type", ["A", "B", "C"])
    @pytest.mark.parametrize("task", ["I", "II"])
    def test_invariants(self, map_type, task):
        """Obstacle count and types, robot clearance and spacing, reachable goals."""
        for seed in range(3):
            s = generate_scene(map_type, task, seed, CFG)
            assert 10 <= len(s.obstacles) <= 30
            kinds = {o.type for o in s.obstacles}
            assert kinds <= {"A": {"box"}, "B": {"cylinder"}, "C": {"box", "cylinder"}}[map_type]
            assert len(s.robots) == 15
            free = ~occupancy_grid(s, 0.05, 0.25)
            labels = free_components(free)
            starts = np.array([r.start for r in s.robots])
            for r in s.robots:
                assert s.clearance(*r.start) >= 0.25 and s.clearance(*r.goal) >= 0.25
                a, b = world_to_cell(r.start), world_to_cell(r.goal)
                assert labels[tuple(a)] != 0 and labels[tuple(a)] == labels[tuple(b)]
                assert math.isclose(r.yaw, math.atan2(*(r.goal - r.start)[::-1]))
                if task == "I":
                    assert np.linalg.norm(r.goal - r.start) >= 5.0
            d = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(15) * 9
            assert d.min() >= 0.5
            if task == "II":
                assert np.allclose(starts[:, 0], 1.0)
                assert all(abs(r.goal[0] - 19.0) < 1e-9 for r in s.robots)
                for o in s.obstacles:
                    x0, _, x1, _ = o.extent()
                    assert x0 >= 1.5 and x1 <= 18.5

    def test_deterministic(self):
        """Same seed -> identical scene; another seed -> another scene."""
        assert (
            generate_scene("C", "I", 5, CFG).to_dict() == generate_scene("C", "I", 5, CFG).to_dict()
        )
        assert (
            generate_scene("C", "I", 5, CFG).to_dict() != generate_scene("C", "I", 6, CFG).to_dict()
        )

    def test_cylinder_size_decision(self):
        """Diameter draws give radii in [0.25, 1.5]; radius draws in [0.5, 3].

        See docs/design.md#cylinder-size.
        """
        d = generate_scene("B", "I", 2, CFG)
        assert all(0.25 <= o.radius <= 1.5 for o in d.obstacles)
        r = generate_scene("B", "I", 2, CFG, cylinder_size="radius", count=2)
        assert all(0.5 <= o.radius <= 3.0 for o in r.obstacles)

    def test_bad_arguments(self):
        """Unknown map type, task or override is refused by name."""
        with pytest.raises(ValueError, match="map_type"):
            generate_scene("D", "I", 0, CFG)
        with pytest.raises(ValueError, match="task"):
            generate_scene("A", "III", 0, CFG)
        with pytest.raises(TypeError, match="nonsense"):
            generate_scene("A", "I", 0, CFG, nonsense=1)


class TestOccupancyGrid:
    """The rasteriser on known geometry."""

    def test_axis_aligned_box(self):
        """A 2 x 1 m box at (10, 10) covers exactly 40 x 20 cells; inflation grows it."""
        scene = _one_box_scene()
        occ = occupancy_grid(scene, 0.05, 0.0, walls=False)
        assert occ.sum() == 40 * 20
        rows, cols = np.nonzero(occ)
        assert (rows.min(), rows.max(), cols.min(), cols.max()) == (190, 209, 180, 219)
        inflated = occupancy_grid(scene, 0.05, 0.25, walls=False)
        # cell centres within 0.25 m: 5 extra cells on each straight side, rounded corners
        assert inflated[200, 175] and not inflated[200, 174]
        assert inflated[185, 200] and not inflated[184, 200]
        assert not inflated[185, 175]  # corner cell: distance hypot(.225,.225)=0.318 > 0.25
        assert inflated.sum() < (40 + 10) * (20 + 10)

    def test_cylinder_area(self):
        """A disc of radius 1 m covers about pi / 0.0025 cells."""
        scene = Scene(obstacles=[Cylinder((7.3, 12.1), 1.0)])
        occ = occupancy_grid(scene, 0.05, 0.0, walls=False)
        assert abs(occ.sum() - math.pi / 0.0025) / (math.pi / 0.0025) < 0.01

    def test_walls_inflated(self):
        """Boundary walls block a band of r_protect along each edge, nothing else."""
        occ = occupancy_grid(Scene(), 0.05, 0.25)
        assert occ[:, :5].all() and occ[:5, :].all() and occ[-5:, :].all() and occ[:, -5:].all()
        assert not occ[5:-5, 5:-5].any()
        assert occupancy_grid(Scene(), 0.05, 0.0).sum() == 0


class TestConfigOnly:
    """Scene parameters come from conf/ only: no code defaults, wired walls."""

    def test_scene_params_read_every_field_from_cfg(self):
        """Every field equals its conf value; a changed conf value reaches the field."""
        from omegaconf import OmegaConf, open_dict

        from giwt.world import SceneParams

        p = SceneParams.from_cfg(CFG)
        assert p.count == CFG.robot.count and p.goal_x == CFG.task.goal_x
        assert p.snapshot_column_x == tuple(CFG.task.snapshot_column_x)
        cfg = OmegaConf.create(OmegaConf.to_container(CFG, resolve=True))
        with open_dict(cfg):
            cfg.world.max_resample = 7
        assert SceneParams.from_cfg(cfg).max_resample == 7
        with pytest.raises(TypeError):  # no field has a code default
            SceneParams()

    def test_missing_section_key_is_named(self):
        """A config without one of the fields fails naming it."""
        from omegaconf import OmegaConf

        from giwt.config import ConfigError
        from giwt.world import SceneParams

        cfg = OmegaConf.create(OmegaConf.to_container(CFG, resolve=True))
        del cfg.task["goal_x"]
        with pytest.raises(ConfigError, match="goal_x"):
            SceneParams.from_cfg(cfg)

    def test_wall_thickness_is_wired(self):
        """The caster walls are world.wall_thickness thick, inner faces on the map edges."""
        boxes, _ = Scene().geometry(wall_thickness=0.5)
        assert boxes.shape == (4, 5)
        sizes = sorted(float(min(b[2], b[3])) for b in boxes)
        assert sizes == [0.5] * 4
        left = boxes[np.argmin(boxes[:, 0])]
        assert left[0] + left[2] / 2 == pytest.approx(0.0)  # inner face on x = 0
        conf_boxes, _ = Scene().geometry(wall_thickness=CFG.world.wall_thickness)
        assert sorted(float(min(b[2], b[3])) for b in conf_boxes) == [CFG.world.wall_thickness] * 4

    def test_wall_thickness_is_required(self):
        """No caller falls back to a copy of the conf value; a bad thickness is named."""
        with pytest.raises(TypeError, match="wall_thickness"):
            Scene().geometry()
        for bad in (0.0, -0.2, float("nan"), None, True):
            with pytest.raises(ValueError, match="world.wall_thickness"):
                Scene().geometry(wall_thickness=bad)
