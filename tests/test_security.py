"""Files read back are data, never code: checkpoints, stores, scenes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from giwt.data import GraphStore
from giwt.train import CheckpointError, load_checkpoint, save_checkpoint
from giwt.world import Scene, SceneFormatError


class Payload:
    """Would create ``marker`` when unpickled (os.system's cousin, harmless here)."""

    def __init__(self, marker) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def tiny_model_cfg():
    from omegaconf import OmegaConf

    from giwt.config import compose_cfg

    return OmegaConf.to_container(compose_cfg(["model=cnn"]).model, resolve=True)


class TestCheckpoint:
    def test_malicious_meta_is_refused_and_never_runs(self, tmp_path):
        """A checkpoint whose meta holds a __reduce__ object: CheckpointError, no marker."""
        marker, path = tmp_path / "ran.txt", tmp_path / "evil.pt"
        torch.save(
            {
                "format": "giwt-checkpoint/1",
                "model_cfg": {"name": "cnn"},
                "state_dict": {},
                "meta": {"note": Payload(marker)},
            },
            path,
        )
        with pytest.raises(CheckpointError, match="evil.pt") as err:
            load_checkpoint(path)
        assert "refused" in str(err.value)
        assert not marker.exists()
        # the payload is real: the unsafe loader would have run it
        torch.load(path, weights_only=False)
        assert marker.exists()

    def test_project_checkpoint_round_trips(self, tmp_path):
        """A checkpoint written by save_checkpoint (numpy scalars in meta) loads back."""
        from giwt.models import build_model_from_cfg

        cfg = tiny_model_cfg()
        torch.manual_seed(0)
        model = build_model_from_cfg(cfg)
        path = tmp_path / "ok.pt"
        save_checkpoint(
            path, model, cfg, {"test_acc": np.float64(0.75), "seed": np.int64(3), "sizes": (1, 2)}
        )
        loaded, have = load_checkpoint(path, expected_model="cnn")
        assert have == cfg
        raw = torch.load(path, weights_only=True)
        assert raw["meta"] == {"test_acc": 0.75, "seed": 3, "sizes": [1, 2]}
        for k, v in model.state_dict().items():
            assert torch.equal(loaded.state_dict()[k], v)

    def test_writer_refuses_objects(self, tmp_path):
        """save_checkpoint refuses a value that would need code to read back."""
        from giwt.models import build_model_from_cfg

        cfg = tiny_model_cfg()
        with pytest.raises(CheckpointError, match="Payload"):
            save_checkpoint(
                tmp_path / "x.pt", build_model_from_cfg(cfg), cfg, {"bad": Payload(tmp_path / "m")}
            )
        assert not (tmp_path / "x.pt").exists()


class TestStoreAndScene:
    def test_object_array_store_is_refused(self, tmp_path):
        """An .npz holding a pickled object array is refused, the object never built."""
        marker, path = tmp_path / "ran.txt", tmp_path / "evil.npz"
        arrays = {
            k: np.zeros(1) for k in ("maps", "cell", "robot_ids", "dist", "bearing", "node_ptr")
        }
        arrays["attr_x"] = np.array([Payload(marker)], dtype=object)
        np.savez(path, **arrays)
        with pytest.raises(ValueError, match="evil.npz.*refused"):
            GraphStore.load(path)
        assert not marker.exists()

    def test_scene_is_json_only(self, tmp_path):
        """A pickle renamed .json is refused as not JSON, nothing unpickled."""
        import pickle

        marker, path = tmp_path / "ran.txt", tmp_path / "scene.json"
        path.write_bytes(pickle.dumps(Payload(marker)))
        with pytest.raises(SceneFormatError, match="scene.json"):
            Scene.load(path)
        assert not marker.exists()
