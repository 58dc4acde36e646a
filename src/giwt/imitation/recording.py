"""Turn policies that label the planner's own key points.

See docs/design.md#planner-key-points and docs/design.md#dagger.

:class:`RecordingTurn` wraps any turn policy. At every key point that DHbug declares it
builds the star graph exactly as :class:`giwt.planner.policies.ModelTurn` does (the same
:func:`giwt.data.graph.build_graph` on the team snapshot of that tick, teammates where they
are at that moment), asks the expert for the A* label at that pose, keeps both as a
:class:`KeyPointRecord`, and returns the wrapped policy's turn. Two wrapped policies:

- :class:`ExpertMixTurn` (exploration, docs/design.md#planner-key-points): the expert's turn
  with probability ``data.expert_mix``, a fair coin otherwise, from a seeded generator;
- the trained :class:`~giwt.planner.policies.ModelTurn` of the previous DAgger round
  (docs/design.md#dagger).

:class:`LabelCache` shares one A* query per pose between the recorder and the exploration
policy, so labelling costs one shortest path per key point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from giwt.planner.policies import DecisionContext, ExpertOracle, PolicyError, TurnPolicy


class LabelCache(ExpertOracle):
    """An :class:`ExpertOracle` that remembers the (label, path length) of each queried pose.

    Args:
        scene: the :class:`giwt.world.Scene`.
        cfg: composed config (world, robot, expert).
    """

    def __init__(self, scene, cfg) -> None:
        super().__init__(scene, cfg)
        self._memo: dict[tuple[float, ...], tuple[int, float]] = {}

    def query(self, xy, goal_xy) -> tuple[int, float]:
        """(label, path length [m]) at ``xy``: +1 left, -1 right, 0 (and inf) unreachable."""
        from giwt.expert import expert_label

        xy = np.asarray(xy, dtype=float)
        goal_xy = np.asarray(goal_xy, dtype=float)
        key = (*xy.tolist(), *goal_xy.tolist())
        if key not in self._memo:
            if np.array_equal(xy, goal_xy):
                self._memo[key] = (0, float("inf"))
            else:
                lab = expert_label(self.scene, xy, goal_xy, free=self.free, cfg=self.cfg)
                self._memo[key] = (int(lab.label), float(lab.length_m))
        return self._memo[key]

    def label(self, xy, goal_xy) -> int:
        """+1 left, -1 right, 0 when the goal cannot be reached from ``xy``."""
        return self.query(xy, goal_xy)[0]


class ExpertMixTurn(TurnPolicy):
    """Exploration of the planner key points: the expert's turn with probability ``mix``, else
    a fair coin (docs/design.md#planner-key-points).

    Two uniforms are drawn per decision whatever the outcome, so the stream of draws, and
    with it the episode, depends only on the seed and the sequence of key points. Where
    the expert has no label (goal unreachable from the pose) the coin decides.

    Args:
        oracle: the expert of the scene.
        mix: probability of the expert's turn, in [0, 1].
        seed: seed (or seed sequence) of ``numpy.random.default_rng``.
    """

    name = "expert_mix"

    def __init__(self, oracle: ExpertOracle, mix: float, seed) -> None:
        if not 0.0 <= float(mix) <= 1.0:
            raise PolicyError(f"expert_mix={mix!r}: must be a probability in [0, 1]")
        self.oracle = oracle
        self.mix = float(mix)
        self.rng = np.random.default_rng(seed)

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """The executed turns, (len(contexts),) int: +1 left, -1 right."""
        draws = self.rng.random((len(contexts), 2))
        out = np.where(draws[:, 1] < 0.5, 1, -1).astype(np.int64)
        for k, ctx in enumerate(contexts):
            if draws[k, 0] < self.mix:
                if ctx.goal_xy is None:
                    raise PolicyError("policy 'expert_mix' needs the goal position in the context")
                label = self.oracle.label(ctx.pose[:2], ctx.goal_xy)
                if label != 0:
                    out[k] = label
        return out


@dataclass(frozen=True)
class KeyPointRecord:
    """One labelled key point of a rollout.

    Attributes:
        robot: the deciding robot. time: [s]. order: how many key points this robot met
            before this one in the episode (0 = its first decision).
        pose: (3,) [x, y, yaw] [m, m, rad]. goal: (2,) [m].
        label: expert turn, +1 left / -1 right. path_length: A* length from the pose [m].
        choice: the turn the wrapped policy executed (+1 / -1).
        graph: the star graph (:func:`giwt.data.graph.build_graph`) a live policy sees.
    """

    robot: int
    time: float
    order: int
    pose: np.ndarray
    goal: np.ndarray
    label: int
    path_length: float
    choice: int
    graph: object


class RecordingTurn(TurnPolicy):
    """Wrap a turn policy; record the graph and the A* label of every key point it decides.

    Key points where the expert has no label (goal unreachable from the pose) are counted
    in :attr:`decisions` but not recorded.

    Args:
        inner: the policy whose turns are executed.
        oracle: the scene's :class:`LabelCache`; pass the same one to ``inner`` to share queries.
        cfg: composed config (``sensor`` builds the graphs).

    Attributes:
        records: the labelled key points, in decision order.
        decisions: (robot -> number of key points met), labelled or not.
    """

    def __init__(self, inner: TurnPolicy, oracle: LabelCache, cfg) -> None:
        self.inner = inner
        self.oracle = oracle
        self.cfg = cfg
        self.name = inner.name
        self.records: list[KeyPointRecord] = []
        self.decisions: dict[int, int] = {}

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """The wrapped policy's turns; records each labelled key point on the way."""
        from giwt.data.graph import build_graph

        turns = np.asarray(self.inner.decide_many(contexts), dtype=np.int64)
        for ctx, turn in zip(contexts, turns, strict=True):
            w = ctx.world
            if w is None or ctx.goal_xy is None:
                raise PolicyError("recording a key point needs the team snapshot and the goal")
            order = self.decisions.get(ctx.index, 0)
            self.decisions[ctx.index] = order + 1
            label, length = self.oracle.query(ctx.pose[:2], ctx.goal_xy)
            if label == 0:  # unreachable from here: no label (as in the snapshot data)
                continue
            graph = build_graph(
                ctx.index, w.positions, ctx.goal_xy, w.scans, w.yaws, w.adjacency, self.cfg
            )
            self.records.append(
                KeyPointRecord(
                    robot=int(ctx.index),
                    time=float(ctx.time),
                    order=order,
                    pose=np.array(ctx.pose, dtype=float),
                    goal=np.array(ctx.goal_xy, dtype=float),
                    label=int(label),
                    path_length=float(length),
                    choice=int(turn),
                    graph=graph,
                )
            )
        return turns
