"""Tests of the bootstrap intervals (giwt.stats) and of the per-graph test
predictions they read (giwt.train.predictions): exact cases, coverage on synthetic data
with a known truth, pairing, and the 1/sqrt(n) law.
"""

from __future__ import annotations

import numpy as np
import pytest

from giwt.stats import (
    accuracy_interval,
    apl_reduction_interval,
    correct_matrix,
    crossed_bootstrap_means,
    gap_closed_interval,
    paired_difference_interval,
    ratio_intervals,
)
from giwt.train.predictions import FIELDS, read_predictions, write_predictions

Z95 = 1.959964  # two-sided 95 % normal quantile


def synthetic_experiment(
    rng: np.random.Generator, seeds: int, graphs: int, p: float, k: float = 2.0, delta: float = 0.03
) -> np.ndarray:
    """0/1 correctness of ``seeds`` runs on one test split of ``graphs`` graphs.

    As on a real split, graph difficulty is shared by every seed: p_g = delta + (1 - 2
    delta) Beta(m k, (1 - m) k), and each seed shifts every graph by d_s ~ U(-delta,
    delta). The expected accuracy over graphs and seeds is exactly ``p``.
    """
    m = (p - delta) / (1 - 2 * delta)
    p_graph = delta + (1 - 2 * delta) * rng.beta(m * k, (1 - m) * k, size=graphs)
    d_seed = rng.uniform(-delta, delta, size=seeds)
    return (rng.random((seeds, graphs)) < p_graph[None] + d_seed[:, None]).astype(np.uint8)


class TestAccuracyInterval:
    """Mean accuracy over seeds and test graphs (crossed seed x graph bootstrap)."""

    def test_all_correct_gives_one(self):
        """All seeds identical and all correct: the interval is [1, 1]."""
        iv = accuracy_interval(np.ones((3, 50)), n_boot=200, seed=0)
        assert (iv.estimate, iv.lo, iv.hi, iv.half_width) == (1.0, 1.0, 1.0, 0.0)

    def test_seed_resampling_has_the_exact_distribution(self):
        """Rows constant at 0.7, 0.8, 0.9 (graphs identical): a draw is the mean of three
        seeds drawn with replacement, so it is 0.7 with probability 1/27 and 0.8 with
        probability 7/27; the interval is [0.7, 0.9].
        """
        values = np.repeat([[0.7], [0.8], [0.9]], 20, axis=1)
        draws = crossed_bootstrap_means(values, n_boot=27_000, seed=1)
        assert abs(np.mean(np.isclose(draws, 0.7)) - 1 / 27) < 0.005
        assert abs(np.mean(np.isclose(draws, 0.8)) - 7 / 27) < 0.01
        iv = accuracy_interval(values, n_boot=27_000, seed=1)
        assert iv.lo == pytest.approx(0.7) and iv.hi == pytest.approx(0.9)

    def test_graphs_are_resampled_once_for_all_seeds(self):
        """Seeds that agree on every graph (one shared split) carry no more information
        than one seed: the half-width stays that of one seed, 1.96 sqrt(p(1-p)/G), and
        does not shrink by sqrt(S) as it would with per-seed graph draws.
        """
        rng = np.random.default_rng(2)
        row = (rng.random(400) < 0.7).astype(float)
        one = accuracy_interval(row[None], n_boot=4000, seed=3)
        three = accuracy_interval(np.tile(row, (3, 1)), n_boot=4000, seed=3)
        p = row.mean()
        analytic = Z95 * np.sqrt(p * (1 - p) / row.size)
        assert one.half_width == pytest.approx(analytic, rel=0.1)
        assert three.half_width == pytest.approx(analytic, rel=0.1)

    def test_coverage_on_synthetic_experiments(self):
        """Over 200 simulated experiments (3 seeds, 300 test graphs, p = 0.8), the 95 %
        interval covers p in 90 to 99 % of cases.
        """
        rng = np.random.default_rng(4)
        p, covered = 0.8, 0
        for e in range(200):
            iv = accuracy_interval(synthetic_experiment(rng, 3, 300, p), n_boot=500, seed=e)
            covered += iv.lo <= p <= iv.hi
        assert 0.90 <= covered / 200 <= 0.99

    def test_half_width_shrinks_as_one_over_sqrt_n(self):
        """Four times the test graphs halve the half-width (up to bootstrap noise)."""
        rng = np.random.default_rng(5)
        small = accuracy_interval((rng.random((1, 400)) < 0.8), n_boot=4000, seed=6)
        large = accuracy_interval((rng.random((1, 1600)) < 0.8), n_boot=4000, seed=6)
        assert small.half_width / large.half_width == pytest.approx(2.0, rel=0.15)

    def test_seeded_and_deterministic(self):
        """The same seed repeats the draws exactly; another seed changes them."""
        values = synthetic_experiment(np.random.default_rng(7), 3, 100, 0.75)
        a = crossed_bootstrap_means(values, n_boot=300, seed=8)
        assert np.array_equal(a, crossed_bootstrap_means(values, n_boot=300, seed=8))
        assert not np.array_equal(a, crossed_bootstrap_means(values, n_boot=300, seed=9))

    def test_draws_are_means_of_resampled_cells(self):
        """Every draw is a mean of S x G cells of the matrix (a multiple of 1/(S G)) inside
        [min, max], and the draws average to the data's mean.
        """
        values = synthetic_experiment(np.random.default_rng(10), 2, 30, 0.6)
        draws = crossed_bootstrap_means(values, n_boot=5000, seed=11)
        scaled = draws * values.size
        np.testing.assert_allclose(scaled, np.round(scaled), atol=1e-9)
        assert draws.mean() == pytest.approx(values.mean(), abs=0.01)

    @pytest.mark.parametrize(
        "bad, match",
        [
            (np.ones(5), "matrix"),
            (np.ones((2, 0)), "matrix"),
            (np.array([[1.0, np.nan]]), "non-finite"),
        ],
    )
    def test_bad_input(self, bad, match):
        """Not a finite (seeds, graphs) matrix: a clear error."""
        with pytest.raises(ValueError, match=match):
            accuracy_interval(bad, n_boot=10, seed=0)
        with pytest.raises(ValueError, match="n_boot"):
            accuracy_interval(np.ones((2, 2)), n_boot=0, seed=0)


class TestPairedDifference:
    """Model minus CNN on the same seeds and graphs."""

    def test_identical_models_give_zero(self):
        """A model against itself: difference 0, interval [0, 0]."""
        values = synthetic_experiment(np.random.default_rng(12), 3, 80, 0.8)
        iv = paired_difference_interval(values, values, n_boot=300, seed=0)
        assert (iv.estimate, iv.lo, iv.hi) == (0.0, 0.0, 0.0)

    def test_paired_is_narrower_than_unpaired_for_correlated_models(self):
        """Two models that mostly fail on the same hard graphs: the paired interval of the
        difference is much narrower than the one from independent draws, and both are
        centred on the same difference.
        """
        rng = np.random.default_rng(13)
        hard = rng.random(500) < 0.25  # graphs both models tend to get wrong
        base = np.tile(~hard, (3, 1)).astype(float)
        flip = rng.random((3, 500)) < 0.06  # the better model fixes a few graphs
        better = np.maximum(base, flip)
        paired = paired_difference_interval(better, base, n_boot=2000, seed=14)
        draws_b = crossed_bootstrap_means(better, n_boot=2000, seed=15)
        draws_a = crossed_bootstrap_means(base, n_boot=2000, seed=16)
        unpaired_lo, unpaired_hi = np.quantile(draws_b - draws_a, [0.025, 0.975])
        assert paired.estimate == pytest.approx(better.mean() - base.mean())
        assert paired.lo > 0  # the paired test sees the gain
        assert unpaired_lo < 0 < unpaired_hi  # independent draws cannot
        assert paired.half_width < 0.5 * (unpaired_hi - unpaired_lo) / 2

    def test_shapes_must_match(self):
        """Different seeds or splits cannot be paired."""
        with pytest.raises(ValueError, match="shapes differ"):
            paired_difference_interval(np.ones((3, 10)), np.ones((2, 10)), n_boot=10, seed=0)


class TestRolloutIntervals:
    """APL reduction against turn-left and the share of the left-A* gap, paired by map."""

    def test_hand_computed_estimates(self):
        """Three maps, one failed by the policy: APL on the two maps both solved."""
        left = np.array([10.0, 20.0, 30.0])
        policy = np.array([8.0, np.inf, 27.0])
        astar = np.array([7.0, 15.0, 24.0])
        red = apl_reduction_interval(policy, left, n_boot=200, seed=0)
        assert red.estimate == pytest.approx((20.0 - 17.5) / 20.0)
        gap = gap_closed_interval(policy, left, astar, n_boot=200, seed=0)
        assert gap.estimate == pytest.approx((20.0 - 17.5) / (20.0 - 15.5))

    def test_degenerate_policies(self):
        """Turn-left itself reduces nothing; the A* oracle closes the whole gap."""
        rng = np.random.default_rng(17)
        left = rng.uniform(20, 40, 50)
        astar = left * rng.uniform(0.6, 0.9, 50)
        same = apl_reduction_interval(left, left, n_boot=300, seed=0)
        assert (same.estimate, same.lo, same.hi) == (0.0, 0.0, 0.0)
        oracle = gap_closed_interval(astar, left, astar, n_boot=300, seed=0)
        assert oracle.lo == pytest.approx(1.0) and oracle.hi == pytest.approx(1.0)
        none = gap_closed_interval(left, left, astar, n_boot=300, seed=0)
        assert none.lo == pytest.approx(0.0) and none.hi == pytest.approx(0.0)

    def test_per_robot_lengths_pool_by_map(self):
        """(maps, robots) lengths: APL over the (map, robot) episodes both solved."""
        left = np.array([[10.0, 12.0], [20.0, np.nan]])
        policy = np.array([[9.0, 12.0], [18.0, 25.0]])
        red = apl_reduction_interval(policy, left, n_boot=100, seed=0)
        assert red.estimate == pytest.approx((42.0 - 39.0) / 42.0)

    def test_reduction_coverage_on_synthetic_maps(self):
        """Policy lengths (1 - r) x left x noise with mean 1: over 200 simulated
        evaluations of 100 maps the 95 % interval covers r in 90 to 99 % of cases.
        """
        rng = np.random.default_rng(18)
        r, covered = 0.1, 0
        for e in range(200):
            left = rng.uniform(20, 40, 100)
            policy = (1 - r) * left * rng.uniform(0.8, 1.2, 100)
            iv = apl_reduction_interval(policy, left, n_boot=500, seed=e)
            covered += iv.lo <= r <= iv.hi
        assert 0.90 <= covered / 200 <= 0.99

    def test_map_resampling_is_paired(self):
        """A policy always 10 % shorter than turn-left on every map: the paired reduction
        is exactly 0.1 on every draw, however much the maps differ in length.
        """
        left = np.random.default_rng(19).uniform(5, 50, 40)
        iv = apl_reduction_interval(0.9 * left, left, n_boot=500, seed=0)
        assert iv.lo == pytest.approx(0.1) and iv.hi == pytest.approx(0.1)

    def test_bad_input(self):
        """Mismatched shapes, or nothing solved by both, are refused."""
        with pytest.raises(ValueError, match="shapes"):
            apl_reduction_interval(np.ones(3), np.ones(4), n_boot=10, seed=0)
        with pytest.raises(ValueError, match="no episode was solved"):
            apl_reduction_interval(
                np.array([np.inf, 1.0]), np.array([1.0, np.nan]), n_boot=10, seed=0
            )


class TestRatioIntervals:
    """Ratios of per-map sums (Table II's agreement, APL, SR, FT), one draw shared."""

    def test_draws_match_resampling_maps_one_by_one(self):
        """The interval is that of the ratio recomputed on maps drawn one at a time.

        The reference draws from the same generator, not through the vectorised counts.
        """
        rng = np.random.default_rng(21)
        den = rng.integers(0, 4, size=(2, 37)).astype(float)
        num = den * rng.uniform(0, 1, size=(2, 37))
        got = ratio_intervals(num, den, n_boot=300, seed=5)
        ref = np.random.default_rng(5)
        picks = [ref.integers(0, 37, 37) for _ in range(300)]
        for k in range(2):
            draws = np.array([num[k, p].sum() / den[k, p].sum() for p in picks])
            lo, hi = np.quantile(draws[np.isfinite(draws)], [0.025, 0.975])
            assert got[k].estimate == pytest.approx(num[k].sum() / den[k].sum())
            assert (got[k].lo, got[k].hi) == (pytest.approx(lo), pytest.approx(hi))

    def test_empty_denominators(self):
        """Draws with no count are dropped; a ratio with no count at all has NaN ends."""
        num = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        den = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        one, none = ratio_intervals(num, den, n_boot=200, seed=0)
        assert (one.estimate, one.lo, one.hi) == (1.0, 1.0, 1.0) and one.n_boot < 200
        assert np.isnan(none.estimate) and np.isnan(none.lo) and none.n_boot == 0

    @pytest.mark.parametrize(
        "num, den, n_boot, match",
        [
            (np.ones((2, 3)), np.ones((2, 4)), 10, "shapes"),
            (np.ones(3), np.ones(3), 10, "shapes"),
            (np.ones((1, 0)), np.ones((1, 0)), 10, "shapes"),
            (np.ones((1, 3)), np.ones((1, 3)), 0, "n_boot"),
        ],
    )
    def test_bad_input(self, num, den, n_boot, match):
        """Unequal or empty shapes, or n_boot < 1, are refused by name."""
        with pytest.raises(ValueError, match=match):
            ratio_intervals(num, den, n_boot=n_boot, seed=0)


class TestPredictions:
    """test_predictions.npz: round trip, no pickle, alignment across seeds."""

    @staticmethod
    def preds(label, predicted) -> dict[str, np.ndarray]:
        label, predicted = np.asarray(label), np.asarray(predicted)
        return {
            "index": np.arange(len(label)),
            "label": label,
            "predicted": predicted,
            "correct": (label == predicted).astype(np.uint8),
            "scene_seed": np.arange(len(label)) // 2,
        }

    def test_round_trip(self, tmp_path):
        """Written arrays read back equal, with the documented dtypes; no temp file left."""
        p = self.preds([0, 1, 1, 0], [0, 0, 1, 1])
        write_predictions(tmp_path / "test_predictions.npz", p)
        back = read_predictions(tmp_path / "test_predictions.npz")
        for key, dtype in FIELDS.items():
            assert back[key].dtype == dtype and np.array_equal(back[key], p[key])
        assert [f.name for f in tmp_path.iterdir()] == ["test_predictions.npz"]

    def test_refuses_pickled_or_inconsistent_files(self, tmp_path):
        """An object array (pickle) or a 'correct' that disagrees is refused by name."""
        bad = tmp_path / "bad.npz"
        np.savez(bad, **{k: np.array([None], dtype=object) for k in FIELDS})
        with pytest.raises(ValueError, match="not a test predictions file"):
            read_predictions(bad)
        p = self.preds([0, 1], [0, 1])
        p["correct"] = np.array([0, 1], dtype=np.uint8)
        with pytest.raises(ValueError, match="disagrees"):
            write_predictions(tmp_path / "x.npz", p)

    def test_correct_matrix_checks_the_split(self):
        """Seeds on one split stack into (seeds, graphs); another split is refused."""
        a, b = self.preds([0, 1, 1], [0, 1, 0]), self.preds([0, 1, 1], [1, 1, 1])
        np.testing.assert_array_equal(correct_matrix([a, b]), [[1, 1, 0], [0, 1, 1]])
        with pytest.raises(ValueError, match="different test split"):
            correct_matrix([a, self.preds([1, 1, 1], [1, 1, 1])])

    def test_predict_matches_the_model(self):
        """evaluate() + test_predictions() give argmax of the model's logits for every
        graph, in store order (batches of 2 over 5 graphs).
        """
        import torch

        from giwt.data.store import GraphStore
        from giwt.models import build_model, random_graph
        from giwt.train.loop import evaluate
        from giwt.train.predictions import test_predictions

        rng = np.random.default_rng(20)
        store = GraphStore(attrs={"r_fov": 2.5, "map_size": 21, "resolution": 0.05, "beams": 360})
        for g, n in enumerate([1, 3, 2, 5, 4]):
            d = random_graph(rng, n, 21, 2.5)
            d.robot_ids = torch.arange(n)
            store.append(
                d,
                y=int(d.y),
                path_length=1.0,
                scene_seed=100 + g,
                scene_index=g,
                snapshot=0,
                robot=0,
                pos=np.zeros(2),
                goal=np.ones(2),
            )
        store.finalize()
        torch.manual_seed(0)
        model = build_model("giwt", map_size=21, encoder_channels=[4, 8, 8], feature_dim=32)
        got = test_predictions(evaluate(model, store, 2, torch.device("cpu"))["predicted"], store)
        with torch.no_grad():
            want = model.eval()(store.batch(np.arange(5))).argmax(1).numpy()
        np.testing.assert_array_equal(got["predicted"], want)
        np.testing.assert_array_equal(got["label"], store.meta["y"])
        np.testing.assert_array_equal(got["scene_seed"], 100 + np.arange(5))
