"""The fusion oracle: known maps from scans, turns on hand-built scenes, the reconstruction
of a store's snapshots, the table on hand-made per-graph frames, and the workflow.

See docs/design.md#fusion-oracle.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest
from conftest import job_counts, with_values
from scipy import ndimage

from giwt.config import ConfigError, compose_cfg, fov_tag
from giwt.data.generate import expert_samples, store_attrs
from giwt.data.store import GraphStore
from giwt.expert import expert_free_grid, expert_label
from giwt.expert.oracle import (
    UNREACHABLE,
    KnownMap,
    SnapshotOracle,
    boundary_band,
    inflate,
    known_map_turns,
    known_turn,
    planning_free,
    scan_cells,
)
from giwt.expert.snapshots import Snapshot, scene_snapshots
from giwt.report.fusion_oracle import (
    MIN_MAPS,
    STATISTICS,
    oracle_table,
    oracle_turns,
    read_turns,
)
from giwt.sensing import make_lidar
from giwt.world import Box, Robot, Scene, generate_scene, occupancy_grid, scene_seed
from giwt.world.scene import scene_path

RES, R_FOV = 0.05, 2.5  # [m] the tiny profile's world.resolution and sensor.r_fov


def snapshot_of(scene: Scene, starts, goals, cfg) -> Snapshot:
    """A hand-placed snapshot: robots at ``starts`` facing their ``goals``, scanned exactly."""
    pos, goal = np.array(starts, dtype=float), np.array(goals, dtype=float)
    yaws = np.arctan2(goal[:, 1] - pos[:, 1], goal[:, 0] - pos[:, 0])
    robots = [Robot(p, float(y), g) for p, y, g in zip(pos, yaws, goal, strict=True)]
    scene = Scene(scene.size, scene.map_type, scene.task, scene.seed, scene.obstacles, robots)
    geometry = scene.geometry(wall_thickness=float(cfg.world.wall_thickness))
    lidar = make_lidar(geometry, backend="fast", beams=cfg.sensor.beams, r_fov=R_FOV, height=0.2)
    try:
        scans = lidar.scan_many(np.column_stack([pos, yaws]))
    finally:
        lidar.close()
    return Snapshot(0, scene, pos, goal, yaws, scans)


def cell_centres(shape) -> tuple[np.ndarray, np.ndarray]:
    """The x and y [m] of every cell centre of a grid (H, W)."""
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
    return (xs + 0.5) * RES, (ys + 0.5) * RES


class TestKnownCells:
    """scan_cells and inflate against exact geometry."""

    SHAPE = (400, 400)

    def test_empty_map_sees_a_disc(self, cfg):
        """Without obstacles in range every cell well inside r_fov is free, none well
        outside is known, and nothing is occupied.
        """
        snap = snapshot_of(Scene(), [(10.02, 10.02)], [(15.0, 10.02)], cfg)
        known = scan_cells(snap.scans, [(10.02, 10.02, 0.0)], self.SHAPE, RES, R_FOV)
        x, y = cell_centres(self.SHAPE)
        d = np.hypot(x - 10.02, y - 10.02)
        assert not known.occupied.any()
        assert known.free[0][d < 1.0].all()  # beams 1 deg apart: 1.7 cm at 1 m
        assert not known.free[0][d > R_FOV + RES].any()

    def test_box_face(self, cfg):
        """Occupied cells hold the box's face, free cells lie outside the box, and the
        cells behind it are unknown.
        """
        box = Box((6.21, 10.0), (0.4, 2.0))  # face at x = 6.01, 0.99 m ahead
        snap = snapshot_of(Scene(obstacles=[box]), [(5.02, 10.02)], [(15.0, 10.02)], cfg)
        known = scan_cells(
            snap.scans, np.column_stack([snap.pos, snap.yaws]), self.SHAPE, RES, R_FOV
        )
        x, y = cell_centres(self.SHAPE)
        clearance = box.distance(x, y)
        occupied, free = known.occupied[0], known.free[0]
        assert occupied[200, 120]  # straight ahead, x = 6.01 in column 120
        assert free[200, 100:120].all() and not free[200, 120:].any()
        assert (clearance[occupied] <= RES / math.sqrt(2) + 1e-9).all()  # cells on the face
        assert (clearance[free] > 0).all()
        assert not (occupied | free)[195:205, 126:135].any()  # behind the box: unseen

    def test_invalid_and_long_ranges(self):
        """NaN beams are skipped; a finite range beyond r_fov reads as no return."""
        scans = np.array([[np.nan, 3.0, 1.0, np.inf]])  # beams at -pi, -pi/2, 0, pi/2
        known = scan_cells(scans, [(10.02, 10.02, 0.0)], self.SHAPE, RES, R_FOV)
        assert not known.free[0][200, :190].any()  # the NaN beam toward -x
        assert known.free[0][:200, 200].sum() >= 49 and not known.occupied[0][:, 200].any()
        assert known.occupied[0][200, 220] and known.occupied[0].sum() == 1

    def test_inflate_matches_distance_transform(self):
        """A cell is blocked exactly when its centre lies closer than r_protect to an
        occupied cell's centre (scipy's exact Euclidean distance transform).
        """
        rng = np.random.default_rng(0)
        occupied = rng.random((60, 70)) < 0.01
        for r_protect in (0.05, 0.25, 0.3):
            reference = ndimage.distance_transform_edt(~occupied) * RES < r_protect
            np.testing.assert_array_equal(inflate(occupied, r_protect, RES), reference)

    def test_fuse_occupied_wins(self):
        """A cell one scan saw free and another hit is occupied in the fused map."""
        free = np.array([[[True, True]], [[False, False]]])
        occupied = np.array([[[False, False]], [[True, False]]])
        fused = KnownMap(free, occupied).fuse([0, 1])
        np.testing.assert_array_equal(fused.occupied, [[True, False]])
        np.testing.assert_array_equal(fused.free, [[False, True]])


#: The pocket scene: node 0 at START faces a wall W1 whose near end (top, y = 18.5) it sees;
#: past that end a pocket closed by W4 and W3 against the top wall, hidden behind W1 and out
#: of node 0's range. Its neighbour stands in the pocket and sees it closed; a third robot
#: sees W1's far (bottom) end.
POCKET = [
    Box((4.7, 16.0), (0.4, 5.0)),  # W1: x 4.5-4.9, y 13.5-18.5
    Box((5.25, 18.2), (0.7, 0.4)),  # W4: x 4.9-5.6, y 18.0-18.4
    Box((5.8, 19.1), (0.4, 2.2)),  # W3: x 5.6-6.0, y 18.0-20.2 (into the top wall)
]
START, GOAL = (3.0, 17.5), (17.0, 17.5)
NEIGHBOUR, THIRD = (5.0, 18.9), (3.0, 12.0)


@pytest.fixture
def pocket(cfg):
    """The pocket snapshot: node 0, its neighbour (1) and a third robot (2)."""
    goals = [GOAL, (7.0, 18.9), (7.0, 12.0)]
    return snapshot_of(Scene(obstacles=POCKET), [START, NEIGHBOUR, THIRD], goals, cfg)


class TestPocket:
    """Own scan, neighbours and team on the pocket scene, where the answers are known."""

    def test_setting(self, pocket, cfg):
        """The geometry is as drawn: the label (full map) is right, node 0 sees W1 but no
        cell of W4 or W3, the neighbour sees W3.
        """
        full = expert_label(pocket.scene, START, GOAL, cfg=cfg)
        assert full.label == -1  # right
        oracle = SnapshotOracle(pocket, cfg)
        x, y = cell_centres(oracle.known.occupied.shape[1:])
        near = [np.asarray(b.distance(x, y)) <= RES for b in POCKET]
        own, mate = oracle.known.occupied[0], oracle.known.occupied[1]
        assert own[near[0]].any() and not own[near[1] | near[2]].any()
        assert mate[near[2]].sum() > 20 and mate[near[1]].any()

    def test_neighbour_corrects_own_turn(self, pocket, cfg):
        """Own scan: left, the way it cannot see is closed (wrong). With the neighbour
        who sees the pocket closed: right (the label). The team agrees.
        """
        turns = SnapshotOracle(pocket, cfg).turns([0, 1])
        assert turns == {"own": 0, "neighbours": 1, "team": 1}

    def test_known_cells_nest(self, pocket, cfg):
        """Team cells contain the neighbours' cells, which contain node 0's own."""
        known = SnapshotOracle(pocket, cfg).known
        maps = [known.fuse(r) for r in ([0], [0, 1], [0, 1, 2])]
        seen = [m.free | m.occupied for m in maps]
        assert (seen[0] <= seen[1]).all() and (seen[1] <= seen[2]).all()
        assert (maps[0].occupied <= maps[1].occupied).all()
        assert (maps[1].occupied <= maps[2].occupied).all()
        assert seen[0].sum() < seen[1].sum() < seen[2].sum()

    def test_no_neighbour(self, pocket, cfg):
        """A graph of node 0 alone plans the same map for own and neighbours."""
        turns = SnapshotOracle(pocket, cfg).turns([0])
        assert turns["neighbours"] == turns["own"] == 0 and turns["team"] == 1

    def test_unknown_occupied(self, pocket, cfg):
        """Read as occupied, unseen cells block: node 0 does not see its goal, so its own
        turn is unreachable where the free reading gives left; the planning grid never
        leaves the seen cells.
        """
        occupied_cfg = with_values(cfg, fusion__oracle__unknown="occupied")
        oracle = SnapshotOracle(pocket, occupied_cfg)
        assert oracle.turns([0, 1])["own"] == UNREACHABLE
        seen = oracle.known.fuse([0])
        assert (oracle.free([0]) <= (seen.free | seen.occupied)).all()
        assert SnapshotOracle(pocket, cfg).turns([0, 1])["own"] == 0

    def test_boundary_is_known(self, pocket, cfg):
        """The walls' r_protect band is blocked whatever the scans saw, as in the expert."""
        band = boundary_band(pocket.scene, cfg)
        unseen = KnownMap(np.zeros(band.shape, bool), np.zeros(band.shape, bool))
        free = planning_free(unseen, band, cfg)
        np.testing.assert_array_equal(~free, band)
        assert band[0].all() and band[:, -1].all() and not band[200, 5:395].any()

    def test_full_map_gives_the_label(self, pocket, cfg):
        """known_turn on the expert's own grid is the label in the store's coding."""
        free = expert_free_grid(pocket.scene, cfg)
        assert known_turn(pocket.scene, free, START, GOAL, cfg) == 1

    def test_bad_unknown_refused(self, pocket, cfg):
        """fusion.oracle.unknown outside free|occupied is refused at composition and by
        the planner grid itself.
        """
        with pytest.raises(ConfigError, match="fusion.oracle.unknown"):
            compose_cfg(["profile=tiny", "fusion.oracle.unknown=maybe"])
        band = boundary_band(pocket.scene, cfg)
        with pytest.raises(ValueError, match="fusion.oracle.unknown='maybe'"):
            planning_free(
                SnapshotOracle(pocket, cfg).known.fuse([0]),
                band,
                with_values(cfg, fusion__oracle__unknown="maybe"),
            )


@pytest.fixture(scope="module")
def built(cfg_global, tmp_path_factory):
    """Two generated Task I maps, their scene files and the store of all their key points."""
    root = tmp_path_factory.mktemp("oracle")
    scenes = root / "scenes"
    store = GraphStore(attrs=store_attrs(cfg_global))
    for k in range(2):
        scene = generate_scene("A", "I", scene_seed(cfg_global.data.seed, 1, k), cfg_global)
        scene.save(scene_path(scenes, k))
        expert_samples(scene, k, cfg_global, store)
    store.finalize()
    store.save(root / "test.npz")
    assert len(store) >= 4 and (np.diff(store.node_ptr) > 1).any()
    return scenes, root / "test.npz", known_map_turns(cfg_global, scenes, store)


class TestKnownMapTurns:
    """known_map_turns on a generated store: reconstruction, invariances, refusals."""

    def test_reconstruction_gives_the_labels(self, built, cfg_global):
        """Each graph's snapshot drawn again gives node 0's stored position, and the
        expert's grid of the map gives its stored label.
        """
        scenes, path, _ = built
        store = GraphStore.load(path)
        for k in (0, 1):
            scene = Scene.load(scene_path(scenes, k))
            free = ~occupancy_grid(scene, RES, float(cfg_global.robot.r_protect))
            geometry = scene.geometry(wall_thickness=float(cfg_global.world.wall_thickness))
            for snap in scene_snapshots(scene, cfg_global, free, geometry):
                mine = np.flatnonzero(
                    (store.meta["scene_index"] == k) & (store.meta["snapshot"] == snap.index)
                )
                for g in mine:
                    i = int(store.meta["robot"][g])
                    assert np.array_equal(snap.pos[i].astype(np.float32), store.meta["pos"][g])
                    turn = known_turn(snap.scene, free, snap.pos[i], snap.goals[i], cfg_global)
                    assert turn == store.meta["y"][g]

    def test_codes_and_determinism(self, built, cfg_global):
        """Turns are 0, 1 or unreachable; a second run repeats them; without neighbours
        own and neighbours agree.
        """
        scenes, path, first = built
        store = GraphStore.load(path)
        again = known_map_turns(cfg_global, scenes, store)
        alone = np.diff(store.node_ptr) == 1
        for name, turns in first.items():
            assert turns.shape == (len(store),) and set(turns) <= {UNREACHABLE, 0, 1}
            np.testing.assert_array_equal(turns, again[name])
        np.testing.assert_array_equal(first["own"][alone], first["neighbours"][alone])

    def test_graphs_are_independent_and_r_com_not_read(self, built, cfg_global):
        """A subset of the graphs gets the same turns, also under another comm.r_com:
        the neighbours are the store's.
        """
        scenes, path, first = built
        keep = np.arange(len(first["own"]))[::-2]
        part = GraphStore.load(path).select(keep)
        other = known_map_turns(with_values(cfg_global, comm__r_com=5.0), scenes, part)
        for name, turns in other.items():
            np.testing.assert_array_equal(turns, first[name][keep])

    def test_position_mismatch_refused(self, built, cfg_global):
        """A graph whose node 0 is not where the snapshot puts it is refused by name."""
        scenes, path, _ = built
        store = GraphStore.load(path)
        g = len(store) - 1
        store.meta["pos"] = store.meta["pos"].copy()
        store.meta["pos"][g, 0] += 0.01
        k = int(store.meta["scene_index"][g])
        with pytest.raises(ValueError, match=rf"scene_{k:05d}\.json: graph {g} .*pos"):
            known_map_turns(cfg_global, scenes, store)

    def test_other_maps_or_sensor_refused(self, built, cfg_global):
        """A store of other maps, or of another sensing range, is refused."""
        scenes, path, _ = built
        store = GraphStore.load(path)
        store.meta["scene_seed"] = store.meta["scene_seed"] + 1
        with pytest.raises(ValueError, match="map seed"):
            known_map_turns(cfg_global, scenes, store)
        with pytest.raises(ValueError, match="r_fov"):
            known_map_turns(with_values(cfg_global, sensor__r_fov=3.0), scenes, store)

    def test_oracle_turns_file(self, built, cfg_global, tmp_path):
        """The job's CSV holds every graph with its label, task and the three turns."""
        scenes, path, first = built
        out = tmp_path / "ds1_r2.5.csv"
        oracle_turns(cfg_global, scenes, path, out)
        frame = read_turns(out)
        store = GraphStore.load(path)
        np.testing.assert_array_equal(frame["label"], store.meta["y"])
        np.testing.assert_array_equal(frame["neighbour_count"], np.diff(store.node_ptr) - 1)
        assert (frame["task"] == "I").all()
        for name, turns in first.items():
            np.testing.assert_array_equal(frame[name], turns)


def frame_of(rows) -> pd.DataFrame:
    """A per-graph oracle frame of rows (map, neighbours, label, own, neighbours, team)."""
    cols = ["scene_index", "neighbour_count", "label", "own", "neighbours", "team"]
    frame = pd.DataFrame(rows, columns=cols)
    return frame.assign(graph=np.arange(len(frame)), snapshot=0, robot=0)


#: ds1 (Task I, two maps), ds2 (Task I, one map) and ds4 (Task II, one map).
FRAMES = {
    "ds1": frame_of(
        [
            (0, 1, 0, 0, 0, 0),  # all agree
            (0, 2, 1, 0, 1, 1),  # both fusions flip to the label
            (1, 0, 0, 0, 0, 1),  # the team flips away
            (1, 1, 1, 1, 0, UNREACHABLE),  # both flip away, the team's goal unreachable
        ]
    ).assign(task="I"),
    "ds2": frame_of([(0, 0, 1, 1, 1, 1)]).assign(task="I"),
    "ds4": frame_of([(0, 1, 1, 0, 1, 1), (0, 0, 0, UNREACHABLE, UNREACHABLE, 0)]).assign(task="II"),
}


class TestTable:
    """The oracle table on hand-made per-graph frames, checked by hand."""

    @pytest.fixture(scope="class")
    def table(self):
        return oracle_table(FRAMES, unknown="free", profile="tiny", n_boot=400, seed=0)

    def test_counts(self, table):
        frame, _ = table
        assert list(frame.index) == ["ds1", "ds2", "ds4", "task I", "task II"]
        ds1 = frame.loc["ds1"]
        assert (ds1["graphs"], ds1["maps"], ds1["with_neighbours"]) == (4, 2, 3)
        assert (ds1["unreachable_own"], ds1["unreachable_team"]) == (0, 1)
        assert (
            frame.loc["ds4", "unreachable_own"] == frame.loc["ds4", "unreachable_neighbours"] == 1
        )
        assert frame.loc["task I", "maps"] == 3  # map 0 of ds1 and map 0 of ds2 are two maps

    def test_shares(self, table):
        frame, _ = table
        expect = {
            "ds1": dict(
                agree_own=0.75,
                agree_neighbours=0.75,
                agree_team=0.5,
                gain_neighbours=0.0,
                gain_team=-0.25,
                flip_neighbours=0.5,
                flip_neighbours_right=0.25,
                flip_neighbours_wrong=0.25,
                flip_team=0.75,
                flip_team_right=0.25,
                flip_team_wrong=0.5,
            ),
            "ds4": dict(
                agree_own=0.0,
                agree_neighbours=0.5,
                agree_team=1.0,
                gain_neighbours=0.5,
                gain_team=1.0,
                flip_neighbours=0.5,
                flip_neighbours_right=0.5,
                flip_neighbours_wrong=0.0,
                flip_team=1.0,
                flip_team_right=1.0,
                flip_team_wrong=0.0,
            ),
            "task I": dict(agree_own=0.8, agree_team=0.6, gain_team=-0.2, flip_team=0.6),
        }
        for group, values in expect.items():
            for key, value in values.items():
                assert frame.loc[group, key] == pytest.approx(value), (group, key)
        for s in ("neighbours", "team"):
            gain = frame[f"flip_{s}_right"] - frame[f"flip_{s}_wrong"]
            np.testing.assert_allclose(frame[f"gain_{s}"], gain)

    def test_intervals(self, table):
        """Map-bootstrap intervals: ds1's own agreement is 1/2 on one map and 1 on the
        other, so its draws are 0.5, 0.75 or 1 and the interval spans [0.5, 1]; a group of
        one map has none.
        """
        frame, tex = table
        assert (frame.loc["ds1", "agree_own_lo"], frame.loc["ds1", "agree_own_hi"]) == (0.5, 1.0)
        for s in STATISTICS:
            row = frame.loc["task I"]
            assert row[f"{s}_lo"] <= row[s] + 1e-12 and row[s] <= row[f"{s}_hi"] + 1e-12
        assert MIN_MAPS == 2 and np.isnan(frame.loc["ds4", "agree_own_lo"])
        assert frame.loc["task I", "agree_own"] == frame.loc["task I", "agree_own"]
        assert "0.750 {\\scriptsize [0.500, 1.000]}" in tex and "+0.500" in tex

    def test_deterministic_and_pool_equals_single(self, table):
        """The same seed gives the same table, and Task II (ds4 alone) equals ds4."""
        again, _ = oracle_table(FRAMES, unknown="free", profile="tiny", n_boot=400, seed=0)
        pd.testing.assert_frame_equal(table[0], again)
        cols = [c for c in table[0].columns if c != "kind"]
        pd.testing.assert_series_equal(
            table[0].loc["task II", cols], table[0].loc["ds4", cols], check_names=False
        )

    def test_empty_dataset(self):
        """A dataset without test graphs gets a row of counts 0 and no statistics."""
        frames = {**FRAMES, "ds5": FRAMES["ds4"].iloc[:0]}
        frame, _ = oracle_table(frames, n_boot=50, seed=0)
        assert frame.loc["ds5", "graphs"] == 0 and np.isnan(frame.loc["ds5", "agree_own"])

    def test_read_turns_refuses(self, tmp_path):
        """A CSV without the oracle's columns is refused, naming the file."""
        path = tmp_path / "bad.csv"
        path.write_text("graph,label\n0,1\n")
        with pytest.raises(ValueError, match="bad.csv.*own"):
            read_turns(path)
        with pytest.raises(FileNotFoundError, match="nosuch.csv"):
            read_turns(tmp_path / "nosuch.csv")


def test_fusion_schedules_the_oracle(tiny_dry_run):
    """`fusion` schedules the table and an oracle job for every dataset at the default
    radii (dry run); the communication-radius sweep may add jobs at its own data tags.
    """
    out = tiny_dry_run("fusion")
    jobs = job_counts(out)
    assert jobs["fusion_oracle"] == 1 and jobs["fusion"] == 1, jobs
    scheduled = re.findall(
        r"rule oracle_turns:\n(?:    .*\n)*?    wildcards: dataset=(\w+), fov=(\S+)\n", out.stdout
    )
    cfg = compose_cfg(["profile=tiny"])
    default = {d for d, tag in scheduled if tag == fov_tag(cfg.sensor.r_fov)}
    assert default == set(cfg.data.catalog), scheduled
