"""The whole paper from one command: the tiny DAG end to end, killed midway and
resumed, then every output and every stage's MLflow runs checked. Plus scale-out configs.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from giwt.utils import default_sigint

ROOT = Path(__file__).resolve().parents[1]

FINAL = [
    "results/tables/table1_accuracy.tex",
    "results/tables/table1_accuracy.csv",
    "results/tables/table2_rollouts.tex",
    "results/tables/table2_rollouts.csv",
    "results/tables/table3_maps.tex",
    "results/tables/table3_maps.csv",
    "results/figures/fov_sweep.pdf",
    "results/figures/fov_sweep.png",
    "results/figures/fov_sweep.csv",
    "results/figures/tsne.pdf",
    "results/figures/tsne.png",
    "results/figures/ft_hist.pdf",
    "results/figures/ft_hist.png",
    "results/figures/trajectories.pdf",
    "results/figures/trajectories.png",
    "results/figures/mode_trace.pdf",
    "results/figures/scene_gallery.pdf",
    "results/tables/table1_paired.tex",
    "results/tables/table1_paired.csv",
    "results/tables/table4_arena.tex",
    "results/tables/table4_arena.csv",
    "results/figures/model_input.pdf",
    "results/figures/model_input.png",
    "results/tables/giwt_ablation.tex",
    "results/tables/giwt_ablation.csv",
    "results/tables/giwt_best.json",
    "results/paper/main.tex",
]
#: What `fusion` adds (its own target), built in the same directory after `all`.
FUSION = (
    [
        f"results/tables/{name}.{ext}"
        for name in (
            "table1_by_neighbours",
            "neighbour_ablation",
            "table1_fusion",
            "table1_fusion_paired",
            "fusion_oracle",
            "split_protocol",
            "fusion_plumbing",
            "tsne_knn",
            "leave_rule",
            "cylinder_size",
        )
        for ext in ("tex", "csv")
    ]
    + [
        f"results/figures/{name}.{ext}"
        for name in ("fusion_vs_rcom", "giwt_attention")
        for ext in ("pdf", "png", "csv")
    ]
    + ["results/fusion.md", "results/fusion_provenance.json", "results/paper/fusion.tex"]
)


def tiny_models(stage: str) -> set[str]:
    """The models the tiny profile trains in a stage's MLflow experiment (train, fov)."""
    from giwt.config import compose_cfg

    cfg = compose_cfg(["profile=tiny"])
    return set(cfg.report.models if stage == "giwt-train" else cfg.fov.models)


def tiny_table1_runs() -> int:
    """Training runs of Table I in the tiny profile (datasets x models x seeds): the least
    the MLflow train experiment of a tiny run must hold.
    """
    from giwt.config import compose_cfg

    cfg = compose_cfg(["profile=tiny"])
    return len(cfg.data.catalog) * len(cfg.report.models) * len(cfg.trainer.seeds)


def _run(tmp_path, repo_env, *args, timeout: int = 3000) -> subprocess.CompletedProcess:
    """Run :func:`_cmd` to the end, its output captured."""
    return subprocess.run(
        _cmd(tmp_path, *args),
        cwd=tmp_path,
        env=repo_env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _cmd(tmp_path, *args):
    """Snakemake on the repository with tmp_path as working directory, profile tiny."""
    return [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "Snakefile"),
        "-d",
        str(tmp_path),
        "-j2",
        *args,
        "--config",
        "profile=tiny",
    ]


def test_child_gets_ctrl_c_back_where_it_was_ignored():
    """A run started from a background shell job inherits SIGINT ignored; the children the
    kill-and-resume test (and giwt.ros.launch) start get the default Ctrl-C back.
    """
    probe = [sys.executable, "-c", "import signal; print(signal.getsignal(signal.SIGINT))"]
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ignored = subprocess.run(probe, capture_output=True, text=True).stdout.strip()
        restored = subprocess.run(
            probe, capture_output=True, text=True, preexec_fn=default_sigint
        ).stdout.strip()
    finally:
        signal.signal(signal.SIGINT, old)
    assert ignored == str(int(signal.SIG_IGN))
    assert "default_int_handler" in restored


@pytest.mark.slow
class TestTinyPipeline:
    """`snakemake -j2 all --config profile=tiny` on a clean directory."""

    def test_kill_resume_and_outputs(self, tmp_path, repo_env):
        """Killed midway, the rerun resumes and finishes; no output is corrupted; every
        table, figure, the paper and every stage's MLflow runs are there.
        """
        first = subprocess.Popen(
            _cmd(tmp_path, "all"),
            cwd=tmp_path,
            env=repo_env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=default_sigint,
        )
        expert = tmp_path / "data" / "expert"
        deadline = time.time() + 300
        while time.time() < deadline and not list(expert.rglob("shard*.npz")):
            assert first.poll() is None, "the first run ended before it could be interrupted"
            time.sleep(1)
        time.sleep(3)  # let other jobs get under way, then interrupt everything mid-run
        os.killpg(first.pid, signal.SIGINT)  # Ctrl-C: snakemake and its running jobs
        try:
            first.wait(120)
        except subprocess.TimeoutExpired:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait(60)
        assert not (tmp_path / "results" / "tables" / "table1_accuracy.tex").exists()
        for f in (tmp_path / "data").rglob("*.npz"):  # whatever was written is complete
            if f.name.startswith("."):  # an interrupted writer's temporary name
                continue
            with np.load(f) as z:
                assert "maps" in z.files, f
        # the rerun: same command, no cleanup by hand
        out = _run(tmp_path, repo_env, "all")
        assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
        for rel in FINAL:
            assert (tmp_path / rel).stat().st_size > 0, rel
        if shutil.which("latexmk"):
            assert (tmp_path / "results" / "paper" / "main.pdf").stat().st_size > 0
        tex = (tmp_path / "results" / "paper" / "main.tex").read_text()
        for name in (
            "table1_accuracy",
            "table2_rollouts",
            "table3_maps",
            "fov_sweep",
            "tsne",
            "ft_hist",
            "trajectories",
            "giwt_ablation",
            "section*{Verdicts}",
        ):
            assert name in tex, name
        table1 = (tmp_path / "results" / "tables" / "table1_accuracy.tex").read_text()
        from giwt.registry import policy

        assert all(policy(m).label in table1 for m in tiny_models("giwt-train"))

        from mlflow import MlflowClient

        client = MlflowClient(f"sqlite:///{tmp_path}/results/mlflow/mlflow.db")
        for name in ("giwt-data", "giwt-train", "giwt-eval", "giwt-fov"):
            exp = client.get_experiment_by_name(name)
            runs = client.search_runs([exp.experiment_id], "tags.profile = 'tiny'")
            assert runs, name
            if name in ("giwt-train", "giwt-fov"):
                assert all("test_acc" in r.data.metrics for r in runs)
                assert {r.data.tags["model"] for r in runs} == tiny_models(name)
        train = client.get_experiment_by_name("giwt-train")
        runs = client.search_runs([train.experiment_id], "tags.profile = 'tiny'")
        assert len(runs) >= tiny_table1_runs()

        # nothing left to do: the DAG is complete and consistent
        dry = _run(tmp_path, repo_env, "all", "-n", timeout=300)
        assert "Nothing to be done" in dry.stdout + dry.stderr
        _check_fusion(tmp_path, repo_env)


def _check_fusion(tmp_path: Path, repo_env: dict) -> None:
    """`fusion` after `all` in the same directory: it reuses the data and Table I runs and
    writes every part, the summary with a verdict for each, and the split protocol's and
    the plumbing check's runs in their own MLflow experiments."""
    import json

    import pandas as pd
    from mlflow import MlflowClient

    from giwt.config import compose_cfg

    out = _run(tmp_path, repo_env, "fusion")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
    for rel in FUSION:
        assert (tmp_path / rel).stat().st_size > 0, rel
    document = (tmp_path / "results" / "paper" / "fusion.tex").read_text()
    for name in ("table1_by_neighbours", "leave_rule", "cylinder_size"):  # a table of each kind
        assert f"\\input{{../tables/{name}.tex}}" in document, name
    if shutil.which("latexmk"):
        assert (tmp_path / "results" / "paper" / "fusion.pdf").stat().st_size > 0
    summary = (tmp_path / "results" / "fusion.md").read_text()
    for heading in (
        "**What Table I excludes.**",
        "**Is there anyone to fuse?**",
        "**Does a graph model use its neighbours' maps?**",
        "**Do fairer graph baselines, or the simplest fusion, beat CNN?**",
        "**How much is there to fuse?**",
        "**Does the split protocol make fusion look better?**",
        "**Does information flow from a neighbour's map to the decision?**",
        "**Where do the features separate the turns?**",
        "**Does a longer communication radius give fusion more to use?**",
        "**Does our leave rule lengthen the fixed-turn paths?**",
        "**Do denser cylinder maps leave more to fuse?**",
        "## Provenance",
    ):
        assert heading in summary, heading
    cfg = compose_cfg(["profile=tiny"])
    # the split protocol: both protocols of every dataset and model, no by-map test graph
    # on a training map, the by-sample merge and runs recorded as such
    sp = cfg.fusion.split_protocol
    frame = pd.read_csv(tmp_path / "results/tables/split_protocol.csv", index_col=0)
    assert len(frame) == len(sp.datasets) * 2 * len(sp.models)
    assert (frame[frame.split_by == "map"].seen_map_share == 0).all()
    assert (frame[frame.split_by == "sample"].seen_map_share > 0).all()
    for d in sp.datasets:
        (manifest,) = (tmp_path / "data/split_sample/datasets" / d).glob("*/manifest.json")
        assert json.loads(manifest.read_text())["config"]["data"]["split_by"] == "sample"
    runs = sorted((tmp_path / "results/runs/split_sample").rglob("metrics.json"))
    assert len(runs) == len(sp.datasets) * len(sp.models) * len(cfg.trainer.seeds)
    # the fusion baselines: each on its datasets, beside CNN, and ablated like Table I's rows
    bl = cfg.fusion.baselines
    paired = pd.read_csv(tmp_path / "results/tables/table1_fusion_paired.csv")
    assert sorted(paired.model) == sorted(bl.models) and set(paired.dataset) == set(bl.datasets)
    ablated = pd.read_csv(tmp_path / "results/tables/neighbour_ablation.csv")
    assert set(bl.models) <= set(ablated.model)
    # the plumbing check: every model scored on the augmented splits, a pass/fail column
    plumbing = pd.read_csv(tmp_path / "results/tables/fusion_plumbing.csv")
    assert set(plumbing.model) == set(cfg.fusion.plumbing.models)
    assert plumbing.passes.dtype == bool
    client = MlflowClient(f"sqlite:///{tmp_path}/results/mlflow/mlflow.db")
    split = client.get_experiment_by_name(cfg.logger.experiments.split)
    logged = client.search_runs([split.experiment_id])
    assert len(logged) == len(runs)
    assert all(r.data.params["data.split_by"] == "sample" for r in logged)
    train = client.get_experiment_by_name(cfg.logger.experiments.train)
    assert all(
        r.data.params["data.split_by"] == "map" for r in client.search_runs([train.experiment_id])
    )
    plumbed = client.get_experiment_by_name(cfg.logger.experiments.plumbing)
    assert client.search_runs([plumbed.experiment_id])
    # the cylinder-size runs: their own experiment, one run a seed, cylinders by radius
    cyl = cfg.fusion.cylinders
    radius = client.get_experiment_by_name(cfg.logger.experiments.cylinders)
    logged = client.search_runs([radius.experiment_id])
    assert len(logged) == len(cyl.datasets) * len(cyl.models) * len(cfg.trainer.seeds)
    assert all(r.data.params["world.cylinder_size"] == "radius" for r in logged)


class TestScaleOut:
    """The SLURM workflow profile and the Hydra submitit launcher resolve."""

    def test_slurm_profile_dry_run(self, tmp_path, repo_env):
        cmd = [
            sys.executable,
            "-m",
            "snakemake",
            "-s",
            str(ROOT / "Snakefile"),
            "-d",
            str(tmp_path),
            "--workflow-profile",
            str(ROOT / "profiles" / "slurm"),
            "-n",
            "--config",
            "profile=paper",
        ]
        out = subprocess.run(
            cmd, cwd=tmp_path, env=repo_env, capture_output=True, text=True, timeout=300
        )
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
        assert "train" in out.stdout

    def test_submitit_launcher_config(self, tmp_path, repo_env):
        cmd = [
            sys.executable,
            "-m",
            "giwt.train",
            "hydra/launcher=slurm",
            "--cfg",
            "hydra",
            "-p",
            "hydra.launcher",
        ]
        out = subprocess.run(
            cmd, cwd=tmp_path, env=repo_env, capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0, out.stderr[-3000:]
        assert "submitit" in out.stdout and "gpus_per_node: 1" in out.stdout

    def test_local_parallel_launcher_config(self, tmp_path, repo_env):
        cmd = [
            sys.executable,
            "-m",
            "giwt.train",
            "hydra/launcher=local_parallel",
            "--cfg",
            "hydra",
            "-p",
            "hydra.launcher",
        ]
        out = subprocess.run(
            cmd, cwd=tmp_path, env=repo_env, capture_output=True, text=True, timeout=120
        )
        assert out.returncode == 0, out.stderr[-3000:]
        assert "joblib" in out.stdout.lower() and "n_jobs: 2" in out.stdout
