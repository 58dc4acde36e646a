"""MovingAI benchmark: both shortest-path implementations reproduce all 130
optimal lengths of the "arena" map, with valid paths.

See docs/design.md#key-points-and-labels.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from giwt.expert import shortest_path, shortest_path_reference

#: the benchmark directory: $GIWT_MOVINGAI_DIR or ../shared/benchmarks/movingai next to
#: the repository
ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = Path(
    os.environ.get("GIWT_MOVINGAI_DIR", ROOT / ".." / "shared" / "benchmarks" / "movingai")
)
FREE_CHARS = ".GS"  # MovingAI: passable terrain; everything else is blocked

IMPLEMENTATIONS = {"numba": shortest_path, "reference": shortest_path_reference}


def read_map(path: Path) -> np.ndarray:
    """A MovingAI ``.map`` file as a bool free grid (rows = y, columns = x)."""
    lines = path.read_text().splitlines()
    header = {}
    k = 0
    while lines[k].strip() != "map":
        key, value = lines[k].split()
        header[key] = value
        k += 1
    rows = lines[k + 1 : k + 1 + int(header["height"])]
    assert all(len(r) == int(header["width"]) for r in rows)
    return np.array([[c in FREE_CHARS for c in r] for r in rows], dtype=bool)


def read_scen(path: Path) -> list[tuple]:
    """Problems ``((start_row, start_col), (goal_row, goal_col), optimal)`` of a ``.scen``."""
    problems = []
    for line in path.read_text().splitlines()[1:]:  # first line: "version 1"
        f = line.split("\t")
        if len(f) < 9:
            continue
        sx, sy, gx, gy = (int(v) for v in f[4:8])
        problems.append(((sy, sx), (gy, gx), float(f[8])))
    return problems


def assert_valid_path(free: np.ndarray, path: np.ndarray, start, goal, length: float) -> None:
    """Each step 8-connected, no corner cutting, all cells free, summed cost = length."""
    path = np.asarray(path)
    assert path.ndim == 2 and path.shape[1] == 2
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(goal)
    assert free[path[:, 0], path[:, 1]].all(), "path crosses a blocked cell"
    steps = np.diff(path, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all(), "a step is not to one of the 8 neighbours"
    total = 0.0
    for (i, j), (di, dj) in zip(path[:-1], steps, strict=True):
        if di and dj:
            assert free[i + di, j] and free[i, j + dj], f"corner cut at {(i, j)}"
            total += math.sqrt(2.0)
        else:
            total += 1.0
    assert total == pytest.approx(length, abs=1e-9)


@pytest.fixture(scope="module")
def arena():
    """The arena map and its 130 problems, or a skip when the benchmark is absent."""
    map_path, scen_path = DATA_DIR / "arena.map", DATA_DIR / "arena.map.scen"
    if not (map_path.exists() and scen_path.exists()):
        pytest.skip(
            f"MovingAI benchmark not found in {DATA_DIR.resolve()} "
            "(set GIWT_MOVINGAI_DIR to the folder holding arena.map and arena.map.scen)"
        )
    return read_map(map_path), read_scen(scen_path)


class TestArenaFiles:
    """The benchmark files read as documented."""

    def test_shape_and_count(self, arena):
        """49 x 49 cells, 130 problems, starts and goals on free cells."""
        free, problems = arena
        assert free.shape == (49, 49)
        assert len(problems) == 130
        for s, g, _ in problems:
            assert free[s] and free[g]


@pytest.mark.parametrize("name", sorted(IMPLEMENTATIONS))
class TestArenaOptimal:
    """Every optimal length is reproduced to 1e-6 by both implementations."""

    def test_all_lengths(self, arena, name):
        """All 130 lengths match and every returned path is a valid MovingAI path."""
        free, problems = arena
        solve = IMPLEMENTATIONS[name]
        wrong = []
        for s, g, optimal in problems:
            path, length = solve(free, s, g)
            if abs(length - optimal) > 1e-6:
                wrong.append((s, g, optimal, length))
                continue
            assert_valid_path(free, path, s, g, length)
        assert not wrong, f"{name}: {len(wrong)} lengths differ, e.g. {wrong[:3]}"

    def test_reversed_problems(self, arena, name):
        """Paths are symmetric: goal to start has the same optimal length."""
        free, problems = arena
        solve = IMPLEMENTATIONS[name]
        for s, g, optimal in problems[::7]:
            assert solve(free, g, s)[1] == pytest.approx(optimal, abs=1e-6)
