"""A trained turn model on a ROS node: encode the own local map, decide from shared features.

Each node encodes its own local map (its scan in its goal frame, exactly the ego node of
the training graph, :func:`giwt.data.build_graph`) and broadcasts the feature on the team
topic. At a key point it builds the same star graph from its scan and its teammates'
poses, keeps its own encoded feature for node 0, puts the features its teammates broadcast
in the other nodes, and runs the model's graph layer and mapper on them
(``forward_encoded``). A teammate's feature is its map in *its own* goal frame (one
feature per robot and tick, not one per receiver), where the offline graph rotates every
map into the decider's goal frame; the edges (distance, bearing, cell) are exact.
"""

from __future__ import annotations

import logging

import numpy as np

from giwt.planner import PolicyError

log = logging.getLogger(__name__)


class SharedFeatureModel:
    """A checkpoint's model split into the part each robot runs and the part the decider runs.

    Args:
        checkpoint: path of a ``giwt-checkpoint/1`` file (any of cnn, sage, gat, giwt).
        cfg: composed config (``sensor`` builds the graphs, ``comm.r_com`` the neighbours).

    Raises:
        PolicyError: a missing or unreadable checkpoint, or one trained with another lidar
            range or map size than ``cfg.sensor``.
    """

    def __init__(self, checkpoint, cfg) -> None:
        from giwt.train import CheckpointError, load_checkpoint

        try:
            self.model, self.model_cfg = load_checkpoint(checkpoint)
        except CheckpointError as err:
            raise PolicyError(str(err)) from err
        for key in ("r_fov", "map_size"):
            want, have = self.model_cfg.get(key), cfg.sensor[key]
            if want is not None and float(want) != float(have):
                raise PolicyError(
                    f"checkpoint {checkpoint} was trained with {key}={want} but "
                    f"the lidar has sensor.{key}={have} (sensor.r_fov sets the "
                    "local-map size)"
                )
        self.name = str(self.model_cfg.get("name"))
        if not getattr(self.model, "shares_features", True):
            raise PolicyError(
                f"checkpoint {checkpoint} holds model {self.name!r}, which fuses the team's "
                "maps before its encoder: the team topic carries encoded features, not maps"
            )
        self.cfg = cfg
        self.feature_dim = int(self.model.feature_dim)

    def graph(self, ranges, pose, goal_xy, others=()):
        """The star graph of this robot (node 0) and ``others`` [(x, y, yaw), ...]."""
        from giwt.data import build_graph

        n = 1 + len(others)
        positions = np.array([[pose[0], pose[1]], *[[o[0], o[1]] for o in others]], float)
        yaws = np.array([pose[2], *[o[2] for o in others]], float)
        scans = np.full((n, len(ranges)), np.inf)  # teammates' maps come as features
        scans[0] = ranges
        adjacency = np.zeros((n, n), dtype=bool)
        adjacency[0, 1:] = True
        return build_graph(0, positions, goal_xy, scans, yaws, adjacency, cfg=self.cfg)

    def encode(self, ranges, pose, goal_xy) -> np.ndarray:
        """(F,) float32 feature of this robot's local map in its goal frame."""
        import torch

        with torch.no_grad():
            return self.model.encode(self.graph(ranges, pose, goal_xy))[0].numpy().copy()

    def decide(self, ranges, pose, goal_xy, own_feature, teammates) -> int:
        """+1 (left) or -1 (right) from the own feature and teammates' (x, y, yaw, feature)."""
        import torch

        g = self.graph(ranges, pose, goal_xy, [t[:3] for t in teammates])
        feats = np.stack([own_feature, *[t[3] for t in teammates]]).astype(np.float32)
        with torch.no_grad():
            logits = self.model.forward_encoded(torch.from_numpy(feats), g)
        return 1 if int(logits.argmax(dim=1)[0]) == 0 else -1  # column 0 = left
