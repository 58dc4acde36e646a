"""World stage demo: generate one map of each type, rasterise it, round-trip its JSON."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from giwt.world.generate import generate_scene
from giwt.world.grid import occupancy_grid
from giwt.world.scene import Scene


def main(show: bool = False) -> dict:
    """Build maps A/B/C for Task I and report their inflated-obstacle share; plot if ``show``."""
    from giwt.config import default_cfg

    cfg = default_cfg()  # a demo: the repository's config
    out = {}
    for map_type in "ABC":
        scene = generate_scene(map_type, "I", 1, cfg)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "scene.json"
            scene.save(path)
            assert Scene.load(path).to_dict() == scene.to_dict()
        occ = occupancy_grid(scene, cfg.world.resolution, cfg.robot.r_protect)
        out[map_type] = {
            "obstacles": len(scene.obstacles),
            "occupied_share": float(occ.mean()),
            "robots": len(scene.robots),
        }
        if show:  # pragma: no cover
            import matplotlib.pyplot as plt

            plt.imshow(occ, origin="lower", extent=(0, 20, 0, 20), cmap="Greys")
            starts = np.array([r.start for r in scene.robots])
            plt.plot(starts[:, 0], starts[:, 1], "r.")
            plt.title(f"map {map_type}")
            plt.show()
    return out


if __name__ == "__main__":  # pragma: no cover
    print(main(show=True))
