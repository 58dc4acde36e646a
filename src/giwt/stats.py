"""Bootstrap intervals for Table I and Table II (docs/design.md#intervals).

Accuracy over seeds and test graphs. Every seed of a (model, dataset) cell is scored on
the same test split, so a score matrix ``values[s, g]`` (seed s, test graph g) has two
crossed sources of variation: the training seed, and which graphs the test split
happens to hold. One bootstrap draw resamples the seeds with replacement *and* one set
of graph indices with replacement, shared by every drawn seed (the test split is shared,
so its sampling error does not average out over seeds), and takes the grand mean. This
is the two-way "pigeonhole" bootstrap of Owen (2007, Ann. Appl. Stat. 1(2)); it counts
the seed x graph residual about twice, so it is slightly conservative, never
anti-conservative, for a shared test set. Resampling graphs independently per seed
would treat the shared split as S independent ones and understate its part by about
1/S. A paired difference (model minus CNN) applies the same draw of seeds and graphs to
both models' matrices, i.e. bootstraps the difference matrix.

Rollouts (Table II) are paired by map: every policy runs on the same evaluation maps, so
one draw resamples maps with replacement and recomputes each policy's APL on the
drawn maps that all compared policies solved.

Intervals are percentile intervals. Every function is pure numpy, vectorised over the
draws (multinomial resampling counts and matrix products, chunked to bound memory), and
deterministic for a given ``seed``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

#: Cells (draws x items) of one chunk of resampling counts, to bound memory.
_CHUNK_CELLS = 1 << 22


@dataclass(frozen=True)
class Interval:
    """A point estimate with its percentile bootstrap interval.

    Attributes:
        estimate: the statistic on the data as observed.
        lo: lower end of the interval.
        hi: upper end of the interval.
        level: the interval's nominal coverage (0.95).
        n_boot: bootstrap draws with a finite statistic.
    """

    estimate: float
    lo: float
    hi: float
    level: float
    n_boot: int

    @property
    def half_width(self) -> float:
        """Half the interval's width."""
        return (self.hi - self.lo) / 2

    def as_dict(self) -> dict[str, float]:
        """Plain dict (for CSV rows and JSON)."""
        return {**asdict(self), "half_width": self.half_width}


def correct_matrix(predictions: Sequence[Mapping[str, np.ndarray]]) -> np.ndarray:
    """Stack per-seed test predictions into the (seeds, graphs) 0/1 matrix of correctness.

    Args:
        predictions: one dict per seed with at least ``index``, ``label`` and ``correct``
            (as :func:`giwt.train.predictions.read_predictions` returns).

    Raises:
        ValueError: no runs, or the runs were not scored on the same test graphs
            (different index or label arrays).
    """
    if not predictions:
        raise ValueError("correct_matrix: no predictions given")
    first = predictions[0]
    for k, p in enumerate(predictions[1:], start=1):
        for key in ("index", "label"):
            if not np.array_equal(np.asarray(p[key]), np.asarray(first[key])):
                raise ValueError(
                    f"correct_matrix: run {k} has a different test split than "
                    f"run 0 (field {key!r} differs); pair runs on one split only"
                )
    return np.stack([np.asarray(p["correct"], dtype=np.float64) for p in predictions])


def crossed_bootstrap_means(values: np.ndarray, *, n_boot: int, seed: int) -> np.ndarray:
    """Bootstrap draws of the grand mean of ``values[s, g]``, seeds and graphs crossed.

    Each draw takes S seeds with replacement and G graph indices with replacement (one
    set, shared by the drawn seeds) and returns the mean of the drawn sub-matrix. With
    counts ``a`` (seeds) and ``b`` (graphs) that is ``a @ values @ b / (S G)``.

    Args:
        values: (S, G) finite scores, e.g. 0/1 correctness; S seeds on the same G graphs.
        n_boot: number of draws (>= 1).
        seed: seed of the resampling generator.

    Returns:
        (n_boot,) float64 draws.

    Raises:
        ValueError: not a non-empty finite 2-D array, or n_boot < 1.
    """
    values = _matrix(values)
    _check_n_boot(n_boot)
    rng = np.random.default_rng(seed)
    n_seeds, n_graphs = values.shape
    chunk = max(1, _CHUNK_CELLS // (n_seeds + n_graphs))
    out = np.empty(n_boot)
    for start in range(0, n_boot, chunk):
        size = min(chunk, n_boot - start)
        a = _resample_counts(rng, n_seeds, size)
        b = _resample_counts(rng, n_graphs, size)
        out[start : start + size] = ((a @ values) * b).sum(axis=1)
    return out / (n_seeds * n_graphs)


def accuracy_interval(
    correct: np.ndarray, *, n_boot: int, seed: int, level: float = 0.95
) -> Interval:
    """Mean test accuracy over seeds and its interval (crossed seed x graph bootstrap).

    Args:
        correct: (S, G) 0/1 correctness of S seeds on the same G test graphs.
        n_boot: bootstrap draws.
        seed: resampling seed.
        level: nominal coverage.
    """
    values = _matrix(correct)
    return _interval(
        float(values.mean()), crossed_bootstrap_means(values, n_boot=n_boot, seed=seed), level
    )


def paired_difference_interval(
    model: np.ndarray, baseline: np.ndarray, *, n_boot: int, seed: int, level: float = 0.95
) -> Interval:
    """Mean accuracy of ``model`` minus ``baseline`` (e.g. CNN), paired on seeds and graphs.

    Row s of both matrices is seed s, column g test graph g of the same split; one draw
    applies the same seeds and graphs to both, i.e. bootstraps ``model - baseline``.

    Raises:
        ValueError: the matrices differ in shape.
    """
    model, baseline = _matrix(model), _matrix(baseline)
    if model.shape != baseline.shape:
        raise ValueError(
            f"paired_difference_interval: shapes differ, {model.shape} vs "
            f"{baseline.shape}: pair the same seeds on the same test graphs"
        )
    return accuracy_interval(model - baseline, n_boot=n_boot, seed=seed, level=level)


def apl_reduction_interval(
    policy: np.ndarray, left: np.ndarray, *, n_boot: int, seed: int, level: float = 0.95
) -> Interval:
    """Relative APL reduction (APL_left - APL_policy) / APL_left, paired by map.

    APL is the mean path length over the episodes that both policies solved; one draw
    resamples the maps with replacement.

    Args:
        policy: path lengths [m] of the policy, (M,) one per map or (M, R) per map and
            robot; a failed episode is NaN or inf.
        left: the same for turn-left, on the same maps (and robots).
        n_boot: bootstrap draws.
        seed: resampling seed.
        level: nominal coverage.

    Raises:
        ValueError: shapes differ, or no episode was solved by both.
    """
    sums, counts = _per_map_sums([policy, left], "apl_reduction_interval")

    def stat(s, n):
        apl_p, apl_l = s[0] / n, s[1] / n
        return (apl_l - apl_p) / apl_l

    return _map_interval(stat, sums, counts, n_boot, seed, level)


def gap_closed_interval(
    policy: np.ndarray,
    left: np.ndarray,
    astar: np.ndarray,
    *,
    n_boot: int,
    seed: int,
    level: float = 0.95,
) -> Interval:
    """Share of the turn-left to A* APL gap that the policy closes, paired by map.

    ``(APL_left - APL_policy) / (APL_left - APL_astar)`` over the episodes that all three
    solved: 0 is no better than turn-left, 1 is as short as the A* oracle.

    Args: as :func:`apl_reduction_interval`, plus ``astar``, the oracle's path lengths.

    Raises:
        ValueError: shapes differ, or no episode was solved by all three.
    """
    sums, counts = _per_map_sums([policy, left, astar], "gap_closed_interval")

    def stat(s, n):
        apl_p, apl_l, apl_a = s[0] / n, s[1] / n, s[2] / n
        return (apl_l - apl_p) / (apl_l - apl_a)

    return _map_interval(stat, sums, counts, n_boot, seed, level)


def _per_map_sums(arrays: list[np.ndarray], who: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-map path-length sums (K, M) and counts (M,) of the episodes all K solved."""
    arrays = [np.asarray(a, dtype=np.float64) for a in arrays]
    shape = arrays[0].shape
    if any(a.shape != shape for a in arrays) or len(shape) not in (1, 2) or shape[0] == 0:
        raise ValueError(
            f"{who}: need equal (maps,) or (maps, robots) arrays, got shapes "
            f"{[a.shape for a in arrays]}"
        )
    arrays = [a.reshape(shape[0], -1) for a in arrays]
    solved = np.logical_and.reduce([np.isfinite(a) for a in arrays])
    if not solved.any():
        raise ValueError(f"{who}: no episode was solved by every compared policy")
    sums = np.stack([np.where(solved, a, 0.0).sum(axis=1) for a in arrays])
    return sums, solved.sum(axis=1).astype(np.float64)


def ratio_intervals(
    numerators: np.ndarray, denominators: np.ndarray, *, n_boot: int, seed: int, level: float = 0.95
) -> list[Interval]:
    """Ratios of item sums, ``sum(numerators[k]) / sum(denominators[k])``, with intervals.

    One draw resamples the items (e.g. the maps of a policy's episodes) with replacement,
    shared by every ratio k, and recomputes each ratio on the drawn items: a mean over
    episodes, robots or decisions is such a ratio of per-map sums. Draws whose
    denominator is 0 are dropped; a ratio with no finite draw gets NaN ends.

    Args:
        numerators: (K, M) per-item sums of K statistics over M items.
        denominators: (K, M) the matching per-item counts (weights).
        n_boot: bootstrap draws.
        seed: resampling seed.
        level: nominal coverage.

    Raises:
        ValueError: the arrays are not equal non-empty (K, M) shapes, or n_boot < 1.
    """
    _check_n_boot(n_boot)
    num = np.asarray(numerators, dtype=np.float64)
    den = np.asarray(denominators, dtype=np.float64)
    if num.ndim != 2 or num.shape != den.shape or 0 in num.shape:
        raise ValueError(
            f"ratio_intervals: need equal non-empty (K, M) numerators and "
            f"denominators, got shapes {num.shape} and {den.shape}"
        )
    k = num.shape[0]
    draws = np.empty((k, n_boot))
    with np.errstate(divide="ignore", invalid="ignore"):
        estimates = num.sum(axis=1) / den.sum(axis=1)
        for part, drawn in _resampled_sums(np.vstack([num, den]), n_boot, seed):
            draws[:, part] = drawn[:k] / drawn[k:]
    out = []
    for estimate, row in zip(estimates, draws, strict=True):
        if np.isfinite(row).any():
            out.append(_interval(float(estimate), row, level))
        else:
            out.append(Interval(float(estimate), np.nan, np.nan, float(level), 0))
    return out


def _map_interval(
    stat, sums: np.ndarray, counts: np.ndarray, n_boot: int, seed: int, level: float
) -> Interval:
    """Bootstrap a ratio statistic of per-map sums by resampling maps (counts w)."""
    _check_n_boot(n_boot)
    estimate = float(stat(sums.sum(axis=1), counts.sum()))
    draws = np.empty(n_boot)
    with np.errstate(divide="ignore", invalid="ignore"):
        for part, drawn in _resampled_sums(np.vstack([sums, counts]), n_boot, seed):
            draws[part] = stat(drawn[:-1], drawn[-1])
    return _interval(estimate, draws, level)


def _resampled_sums(sums: np.ndarray, n_boot: int, seed: int):
    """Yield (draw slice, (K, size) row sums over resampled maps), chunk by chunk.

    ``sums`` is (K, M); draw b takes its M columns (maps) with replacement.
    """
    _check_n_boot(n_boot)
    rng = np.random.default_rng(seed)
    n_maps = sums.shape[1]
    chunk = max(1, _CHUNK_CELLS // n_maps)
    for start in range(0, n_boot, chunk):
        size = min(chunk, n_boot - start)
        w = _resample_counts(rng, n_maps, size)
        yield slice(start, start + size), sums @ w.T


def _resample_counts(rng: np.random.Generator, n: int, size: int) -> np.ndarray:
    """(size, n) counts of each item in ``size`` resamples of n items with replacement."""
    picks = rng.integers(0, n, size=(size, n)) + (np.arange(size) * n)[:, None]
    return np.bincount(picks.ravel(), minlength=size * n).reshape(size, n)


def _interval(estimate: float, draws: np.ndarray, level: float) -> Interval:
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    draws = draws[np.isfinite(draws)]
    if draws.size == 0:
        raise ValueError("no bootstrap draw gave a finite statistic")
    lo, hi = np.quantile(draws, [(1 - level) / 2, (1 + level) / 2])
    return Interval(estimate, float(lo), float(hi), float(level), int(draws.size))


def _matrix(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2 or 0 in values.shape:
        raise ValueError(f"need a non-empty (seeds, graphs) matrix, got shape {values.shape}")
    if not np.isfinite(values).all():
        raise ValueError("the (seeds, graphs) matrix holds non-finite values")
    return values


def _check_n_boot(n_boot: int) -> None:
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
