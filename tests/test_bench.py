"""The bench stage: one registry drives the CLI; kernel and baseline agree.

See docs/design.md#performance-targets.

No time is asserted; the tests that run a benchmark are ``slow``.
"""

from __future__ import annotations

import importlib

import pytest

from giwt.bench import BENCHES
from giwt.bench.__main__ import build_parser


class TestRegistry:
    """``python -m giwt.bench NAME``: the subcommands are the registry's names."""

    def test_subcommands_are_the_registry(self):
        """Every registered name (and ``all``) parses, with its seed and overrides."""
        parser = build_parser()
        for name in [*BENCHES, "all"]:
            args = parser.parse_args([name, "--seed", "3", "sensor.beams=90"])
            assert (args.which, args.seed, args.overrides) == (name, 3, ["sensor.beams=90"])

    def test_unknown_name_is_refused(self):
        """A name outside the registry is an argparse error."""
        with pytest.raises(SystemExit):
            build_parser().parse_args(["gpu"])

    @pytest.mark.parametrize("name", list(BENCHES))
    def test_each_entry_has_a_run(self, name):
        """Each registered module exposes ``run(cfg, seed=...)``."""
        run = importlib.import_module(BENCHES[name].module).run
        assert run.__code__.co_varnames[:2] == ("cfg", "seed")


@pytest.mark.slow
class TestSameAnswers:
    """Small real runs: the fast kernel and its baseline agree on the same inputs."""

    def test_lidar_backends_agree(self, cfg):
        """The fast and pybullet lidars agree to 1 cm on at least 99 % of the benchmark's rays."""
        from giwt.bench.lidar import benchmark_lidar
        from giwt.world import generate_scene

        res = benchmark_lidar(
            generate_scene("A", "I", 0, cfg), cfg, n_poses=20, beams=90, min_time=0.0
        )
        assert res["rays"] == 20 * 90
        assert res["agree_1cm"] >= 0.99

    def test_astar_lengths_equal(self, cfg):
        """The numba A* and the heapq reference find the same lengths on every query."""
        from giwt.bench.astar import benchmark_shortest_path

        out = benchmark_shortest_path(cfg, n_queries=2, size=100, seed=1, repeats=1)
        assert out["n_queries"] == 2 and out["lengths_equal"] is True

    def test_rtf_labels_do_not_steer(self, cfg):
        """Labelling the decisions with the expert leaves the rollout's paths unchanged."""
        from giwt.bench.sim import benchmark_rtf

        out = benchmark_rtf(cfg, seed=0, sim_seconds=5.0)
        assert out["robots"] == 15 and out["collisions"] == 0
        assert out["sim_time_s"] == pytest.approx(5.0, abs=0.11)
        assert out["same_trajectories"] is True
