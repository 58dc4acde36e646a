"""The cylinder-size table: Table I's cylinder maps under both readings of the size, from
hand-built runs with known outcomes, its verdict, and its jobs."""

from __future__ import annotations

import json

import pytest
from conftest import job_counts

from giwt.config import ConfigError, compose_cfg
from giwt.report.cylinder_size import cylinder_size_table
from giwt.report.fusion_summary import VERDICTS, cylinder_verdict


def manifest(path, graphs, mean_nodes):
    path.parent.mkdir(parents=True, exist_ok=True)
    test = {"graphs": graphs, "mean_nodes": mean_nodes, "left_share": 0.5}
    path.write_text(json.dumps({"dataset": "ds5", "counts": {"test": test}}))
    return str(path)


def test_both_readings_by_hand(tmp_path, fake_training_run):
    """Diameter runs: CNN 2/4, GIWT 3/4; radius runs: CNN 3/4, GIWT 4/4. Each reading's
    accuracy, its paired difference (+0.25 both) and its manifest's nodes per graph."""
    radius_dir = tmp_path / "radius"
    radius_dir.mkdir()
    radius = []
    for model, correct in (("cnn", [1, 1, 1, 0]), ("giwt_best", [1, 1, 1, 1])):
        fake_training_run(model, "ds5", 0, correct)
        moved = radius_dir / model
        (tmp_path / "runs" / "ds5" / model / "seed0").rename(moved)
        radius.append(str(moved / "metrics.json"))
    diameter = [  # written where the radius runs were, after they moved
        fake_training_run("cnn", "ds5", 0, [1, 0, 1, 0]),
        fake_training_run("giwt_best", "ds5", 0, [1, 1, 1, 0]),
    ]
    frame, tex = cylinder_size_table(
        radius,
        diameter,
        radius_manifests=[manifest(tmp_path / "r/manifest.json", 4, 3.5)],
        diameter_manifests=[manifest(tmp_path / "d/manifest.json", 4, 2.0)],
        n_boot=100,
    )
    got = {(r.cylinder_size, r.model): r for r in frame.itertuples()}
    assert got["diameter", "cnn"].test_acc_mean == pytest.approx(0.5)
    assert got["radius", "giwt_best"].test_acc_mean == pytest.approx(1.0)
    assert got["diameter", "giwt_best"].diff == pytest.approx(0.25)
    assert got["radius", "giwt_best"].diff == pytest.approx(0.25)
    assert (got["diameter", "cnn"].test_mean_nodes, got["radius", "cnn"].test_mean_nodes) == (
        2.0,
        3.5,
    )
    assert r"\label{table:cylinder_size}" in tex and "nodes / graph, radius" in tex
    text = cylinder_verdict(frame)
    assert VERDICTS["cylinder_size"] is cylinder_verdict
    assert "ds5, GIWT (best on val) minus CNN: +0.250 [" in text
    assert "by diameter (2.00 nodes a graph)" in text and "by radius (3.50 nodes a graph)" in text


def test_bad_values_named():
    with pytest.raises(ConfigError, match=r"fusion\.cylinders\.models"):
        compose_cfg(["fusion.cylinders.models=[giwt_best]"])
    with pytest.raises(ConfigError, match=r"fusion\.cylinders\.datasets"):
        compose_cfg(["fusion.cylinders.datasets=[ds9]"])


def test_fusion_builds_the_radius_chain(tiny_dry_run):
    """`fusion` builds scenes, expert data and splits drawn by radius for each dataset
    of fusion.cylinders, trains each model there, and builds the table; `all` does not."""
    cfg = compose_cfg(["profile=tiny"])
    c = cfg.fusion.cylinders
    out = tiny_dry_run("fusion")
    jobs = job_counts(out)
    assert jobs["radius_scenes"] == len(c.datasets) and jobs["cylinder_size"] == 1, jobs
    assert jobs["radius_train"] == len(c.datasets) * len(c.models), jobs
    commands = [line for line in out.stdout.splitlines() if "giwt.train.seeds" in line]
    for m in c.models:
        (command,) = [
            x for x in commands if f"results/runs/cylinder_radius/{c.datasets[0]}/{m} " in x
        ]
        assert (
            "world.cylinder_size=radius" in command
            and "paths.data_dir=data/cylinder_radius " in command
        )
        assert "trainer.experiment=cylinders" in command
    every = tiny_dry_run("all").stdout
    assert "cylinder_radius" not in every and "cylinder_size" not in every
