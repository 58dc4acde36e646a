"""Turn policies of the DHbug key points: left, right, random, astar and the models.

See docs/design.md#planner-and-rollouts.

A policy is called at each key point with a :class:`DecisionContext` and returns +1 (left,
mode C) or -1 (right, mode D). :meth:`TurnPolicy.decide_many` decides for several robots
at once, so the learned policies run one batched forward pass per planner tick.

- ``left`` / ``right``: fixed turns (the paper's baselines).
- ``random``: a fair coin from a seeded generator.
- ``astar``: the expert label at the current pose (the optimal path on the inflated grid,
  docs/design.md#expert-label), the oracle upper bound.
- ``cnn`` / ``sage`` / ``gat`` / ``giwt``: a trained checkpoint fed the same star graph as in
  training (:func:`giwt.data.graph.build_graph`), built live from the current scans and
  communication neighbours; logits column 0 = left, 1 = right.
"""

from __future__ import annotations

import abc
import hashlib
import json
import logging
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from giwt.registry import model_policies, policy_names

log = logging.getLogger(__name__)

#: Every policy name run_episode accepts.
POLICIES = policy_names()
#: The policies that need a trained checkpoint.
MODEL_POLICIES = model_policies()


class PolicyError(ValueError):
    """An unknown policy, or a policy without (or with the wrong) checkpoint."""


@dataclass(frozen=True)
class WorldSnapshot:
    """What the team knows at one tick, shared by the contexts of that tick.

    Attributes:
        positions: (N, 2) robot positions [m]. yaws: (N,) headings [rad].
        scans: (N, beams) raw scans [m] (no teammates drawn, docs/design.md#robots-in-the-scan).
        adjacency: (N, N) bool communication graph (docs/design.md#communication-graph).
        goals: (N, 2) goal positions [m].
    """

    positions: np.ndarray
    yaws: np.ndarray
    scans: np.ndarray
    adjacency: np.ndarray
    goals: np.ndarray


@dataclass(frozen=True)
class DecisionContext:
    """One robot at a key point.

    Attributes:
        index: the deciding robot. time: [s].
        pose: (3,) [x, y, yaw] (odometry; the world pose in the simulator).
        ranges: (beams,) its raw scan [m].
        goal_bearing: [rad] relative to the heading. goal_distance: [m] or None.
        neighbours: indices of its communicating teammates.
        goal_xy: (2,) goal position [m] where known (simulator, expert and models).
        world: the team snapshot (simulator), needed by the model policies.
    """

    index: int
    time: float
    pose: np.ndarray
    ranges: np.ndarray
    goal_bearing: float
    goal_distance: float | None
    neighbours: tuple[int, ...] = ()
    goal_xy: np.ndarray | None = None
    world: WorldSnapshot | None = None


class TurnPolicy(abc.ABC):
    """Base class: +1 (left) or -1 (right) for each deciding robot."""

    name = "base"

    def __call__(self, ctx: DecisionContext) -> int:
        """The turn of one robot: :meth:`decide_many` on a batch of one."""
        return int(self.decide_many([ctx])[0])

    @abc.abstractmethod
    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """Turns of several robots deciding at the same tick, (len(contexts),) int."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class FixedTurn(TurnPolicy):
    """Always the same turn: ``left`` (+1) or ``right`` (-1)."""

    def __init__(self, direction: int) -> None:
        if direction not in (1, -1):
            raise PolicyError(f"FixedTurn direction={direction!r}: must be +1 or -1")
        self.direction = int(direction)
        self.name = "left" if direction == 1 else "right"

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """The fixed direction for every robot, whatever it sees."""
        return np.full(len(contexts), self.direction, dtype=np.int64)


class RandomTurn(TurnPolicy):
    """A fair coin per decision from ``numpy.random.default_rng(seed)``."""

    name = "random"

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(int(seed))

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """One coin flip per robot, drawn in context order from the policy's generator."""
        return np.where(self.rng.random(len(contexts)) < 0.5, 1, -1).astype(np.int64)


_FREE_CACHE: OrderedDict[str, np.ndarray] = OrderedDict()
_FREE_CACHE_SIZE = 4


def scene_free_grid(scene, cfg) -> np.ndarray:
    """The expert's inflated free grid of a scene, cached by the scene's content.

    The evaluation runs every policy on the same map in one process; the grid is computed
    once per map and configuration.
    """
    from giwt.expert import expert_free_grid

    key = hashlib.sha1(
        json.dumps(
            [
                scene.to_dict()["obstacles"],
                list(scene.size),
                float(cfg.world.resolution),
                float(cfg.robot.r_protect),
            ],
            sort_keys=True,
        ).encode()
    ).hexdigest()
    if key in _FREE_CACHE:
        _FREE_CACHE.move_to_end(key)
        return _FREE_CACHE[key]
    free = expert_free_grid(scene, cfg)
    _FREE_CACHE[key] = free
    while len(_FREE_CACHE) > _FREE_CACHE_SIZE:
        _FREE_CACHE.popitem(last=False)
    return free


class ExpertOracle:
    """The expert label at any pose of one scene; the grid is built lazily.

    See docs/design.md#expert-label.

    Args:
        scene: the :class:`giwt.world.Scene`.
        cfg: composed config (world, robot, expert).
    """

    def __init__(self, scene, cfg) -> None:
        self.scene = scene
        self.cfg = cfg
        self._free: np.ndarray | None = None

    @property
    def free(self) -> np.ndarray:
        """The inflated free grid (computed on first use)."""
        if self._free is None:
            self._free = scene_free_grid(self.scene, self.cfg)
        return self._free

    def label(self, xy, goal_xy) -> int:
        """+1 left, -1 right, 0 when the goal cannot be reached from ``xy``."""
        from giwt.expert import expert_label

        xy = np.asarray(xy, dtype=float)
        goal_xy = np.asarray(goal_xy, dtype=float)
        if np.array_equal(xy, goal_xy):
            return 0
        return int(expert_label(self.scene, xy, goal_xy, free=self.free, cfg=self.cfg).label)


class AstarTurn(TurnPolicy):
    """The expert label at the current pose (the oracle upper bound).

    Where the expert has no label (no path from this pose on the inflated grid) the turn
    is ``planner.astar_fallback``.
    """

    name = "astar"

    def __init__(self, oracle: ExpertOracle, fallback: int = -1) -> None:
        self.oracle = oracle
        self.fallback = int(fallback)

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """The expert label at each robot's pose, the fallback turn where it has none."""
        out = []
        for ctx in contexts:
            if ctx.goal_xy is None:
                raise PolicyError("policy 'astar' needs the goal position in the context")
            label = self.oracle.label(ctx.pose[:2], ctx.goal_xy)
            out.append(label if label != 0 else self.fallback)
        return np.asarray(out, dtype=np.int64)


class ModelTurn(TurnPolicy):
    """A trained turn model (cnn, sage, gat or giwt) on the live star graph.

    Args:
        name: the model policy's name; the checkpoint must hold its registry model.
        checkpoint: path of a ``giwt-checkpoint/1`` file.
        cfg: composed config (``sensor`` builds the graphs).
    """

    def __init__(self, name: str, checkpoint, cfg) -> None:
        import torch

        from giwt.registry import policy
        from giwt.train.checkpoint import CheckpointError, load_checkpoint
        from giwt.train.runtime import resolve_device

        self.name = name
        self.cfg = cfg
        try:  # a policy trained on planner key points or DAgger data holds its base model
            self.model, self.model_cfg = load_checkpoint(
                checkpoint, expected_model=policy(name).model
            )
        except CheckpointError as err:
            raise PolicyError(f"policy {name!r}: {err}") from err
        self.device = resolve_device(cfg)  # the rollout runs the model where training did
        if self.device.type == "cpu":
            # and on as many threads: a decision is a batch of at most a team's graphs, where
            # more threads than trainer.threads (1) only spin against a parallel job
            torch.set_num_threads(int(cfg.trainer.threads))
        self.model.to(self.device)
        for key in ("r_fov", "map_size"):
            want = self.model_cfg.get(key)
            have = cfg.sensor[key]
            if want is not None and float(want) != float(have):
                raise PolicyError(
                    f"policy {name!r}: checkpoint {checkpoint} was trained with "
                    f"{key}={want} but sensor.{key}={have}"
                )

    def decide_many(self, contexts: Sequence[DecisionContext]) -> np.ndarray:
        """The model's argmax turn on each robot's live star graph, in one batch."""
        import torch
        from torch_geometric.data import Batch

        from giwt.data.graph import build_graph

        graphs = []
        for ctx in contexts:
            w = ctx.world
            if w is None or ctx.goal_xy is None:
                raise PolicyError(f"policy {self.name!r} needs the team snapshot and the goal")
            graphs.append(
                build_graph(
                    ctx.index, w.positions, ctx.goal_xy, w.scans, w.yaws, w.adjacency, self.cfg
                )
            )
        with torch.no_grad():
            batch = Batch.from_data_list(graphs).to(self.device, non_blocking=True)
            logits = self.model(batch).float()
        col = logits.argmax(dim=1).cpu().numpy()
        return np.where(col == 0, 1, -1).astype(np.int64)  # column 0 = left, 1 = right


def make_policy(
    name: str,
    scene=None,
    checkpoint=None,
    seed: int = 0,
    *,
    cfg,
    oracle: ExpertOracle | None = None,
) -> TurnPolicy:
    """Build a turn policy by name.

    Args:
        name: one of :data:`POLICIES`.
        scene: the scene (``astar`` builds its expert on it).
        checkpoint: checkpoint path, required by the model policies.
        seed: seed of ``random``.
        cfg: composed config (planner, expert; the model policies' model and data).
        oracle: an :class:`ExpertOracle` to share (``astar``).

    Raises:
        PolicyError: unknown name, a model policy without a checkpoint, or a checkpoint of
            another model.
    """
    if name not in POLICIES:
        raise PolicyError(f"unknown policy {name!r}: choose one of {', '.join(POLICIES)}")
    if name in MODEL_POLICIES:
        if checkpoint is None:
            raise PolicyError(f"policy {name!r} needs a trained checkpoint (checkpoint=PATH)")
        return ModelTurn(name, checkpoint, cfg)
    if checkpoint is not None:
        log.warning("policy %r takes no checkpoint; ignoring %s", name, checkpoint)
    if name == "left":
        return FixedTurn(1)
    if name == "right":
        return FixedTurn(-1)
    if name == "random":
        return RandomTurn(seed)
    if oracle is None:
        if scene is None:
            raise PolicyError("policy 'astar' needs the scene")
        oracle = ExpertOracle(scene, cfg)
    return AstarTurn(oracle, int(cfg.planner.astar_fallback))
