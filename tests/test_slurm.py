"""The SLURM path for real: on a live single-node cluster with accounting
(workflow/slurm/cluster.sh), a sub-DAG of the tiny pipeline through the executor plugin (one
dataset's data stage, training jobs with a GPU request, a report chain that reads one of their
checkpoints), a job failing on purpose and the resume after the fix, a Hydra multirun through
submitit, and the bad-input checks made before any job is submitted. The whole tiny pipeline
runs end to end once, locally, in tests/test_pipeline.py; here each SLURM job costs its
submission and a second Snakemake in the job step, so a few jobs show the same behaviour.

Skipped, with the reason, only when the SLURM binaries are absent; GIWT_REQUIRE_SLURM=1 (set by
.ci/run) turns that skip into a failure.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import skip_or_fail

ROOT = Path(__file__).resolve().parents[1]
CLUSTER_SH = ROOT / "workflow" / "slurm" / "cluster.sh"
PROFILE = ROOT / "profiles" / "slurm"
ACCOUNT = os.environ.get("GIWT_SLURM_ACCOUNT", "giwt")  # cluster.sh's defaults
PARTITION = os.environ.get("GIWT_SLURM_PARTITION", "debug")
BINARIES = (
    "sbatch",
    "sacct",
    "sinfo",
    "scontrol",
    "sacctmgr",
    "slurmctld",
    "slurmd",
    "slurmdbd",
    "munged",
    "mariadbd",
)
# a CPU-only run of the tiny profile: drop the profile's per-rule sizes (GPU, 8 CPUs, 16 GB)
CPU_ONLY = ["--set-resources", "train:gpu=0", "fov_train:gpu=0"]
# poll sacct every 2 s at first on this one-node cluster (the plugin's default is 40 s)
FAST_POLL = ["--slurm-init-seconds-before-status-checks", "2"]

pytestmark = pytest.mark.slurm


def _which(name):
    return shutil.which(name) or (Path("/usr/sbin") / name).exists()


def require_slurm():
    """Skip, naming what is missing, when SLURM is not installed; fail under
    GIWT_REQUIRE_SLURM=1 (CI).
    """
    missing = [b for b in BINARIES if not _which(b)]
    if missing:
        reason = (
            f"SLURM not installed (missing {', '.join(missing)}): apt-get install "
            "slurm-wlm slurmdbd munge mariadb-server"
        )
        skip_or_fail(reason, "GIWT_REQUIRE_SLURM")


@pytest.fixture(scope="module")
def cluster():
    """The running cluster (started here, and stopped after the module, when it was not up)."""
    require_slurm()
    started = False
    if subprocess.run([str(CLUSTER_SH), "status"], capture_output=True).returncode != 0:
        up = subprocess.run([str(CLUSTER_SH), "up"], capture_output=True, text=True, timeout=600)
        assert up.returncode == 0, up.stderr[-3000:]
        started = True
    yield
    if started:
        subprocess.run([str(CLUSTER_SH), "down"], capture_output=True, timeout=300)


def slurm_env(root, **extra):
    """Environment of a SLURM run of the repository against ``root``."""
    env = dict(
        os.environ,
        GIWT_ROOT=str(root),
        MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR="false",
        GIWT_SLURM_ACCOUNT=ACCOUNT,
        GIWT_SLURM_PARTITION=PARTITION,
    )
    env.update(extra)
    return env


def snakemake_slurm(root, *args, env=None, timeout=3600):
    """``snakemake --workflow-profile profiles/slurm`` on ``root``, profile tiny."""
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(ROOT / "Snakefile"),
        "-d",
        str(root),
        "--workflow-profile",
        str(PROFILE),
        *args,
        "--config",
        "profile=tiny",
    ]
    return subprocess.run(
        cmd, cwd=root, env=env or slurm_env(root), capture_output=True, text=True, timeout=timeout
    )


def job_stats(text):
    """The per-rule job counts of the 'Job stats' table Snakemake prints before running."""
    block = text.split("Job stats:", 1)[1].split("total", 1)[0]
    return {m[1]: int(m[2]) for m in re.finditer(r"^(\w+)\s+(\d+)\s*$", block, re.M)}


def sacct_jobs(workdir, since):
    """The SLURM jobs (allocations, not steps) run from ``workdir`` since ``since``: one dict
    of sacct fields each, with the rule the plugin wrote into the comment.
    """
    fields = "JobID,State,Comment,WorkDir,ReqTRES,AllocTRES,Timelimit,Submit,Start,End"
    out = subprocess.run(
        ["sacct", "-n", "-P", "-X", "-S", since, "-o", fields],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    jobs = []
    for line in out.splitlines():
        job = dict(zip(fields.split(","), line.split("|"), strict=True))
        if job["WorkDir"] != str(workdir):
            continue
        m = re.match(r"rule_(\w+?)(_wildcards_.*)?$", job["Comment"])
        job["rule"] = m[1] if m else None
        jobs.append(job)
    return jobs


ACTIVE_STATES = {"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "SUSPENDED", "REQUEUED"}


def settled_jobs(workdir, since, timeout=180.0):
    """``sacct_jobs`` once none of them is still pending, running or completing: submitit hands
    back a result as soon as the job has written it, a moment before SLURM ends the job.
    """
    deadline = time.monotonic() + timeout
    while True:
        jobs = sacct_jobs(workdir, since)
        active = any(j["State"].split()[0] in ACTIVE_STATES for j in jobs)
        if not active or time.monotonic() > deadline:
            return jobs
        time.sleep(2.0)


def tres(text):
    """A TRES string (``cpu=1,mem=4000M,gres/gpu=1``) as a dict."""
    return dict(kv.split("=", 1) for kv in text.split(",") if kv)


def check_mlflow(root, models):
    """The sub-DAG's stages are in MLflow: data runs, and training runs of exactly ``models``
    with their test accuracy; no run of any experiment failed.
    """
    from mlflow import MlflowClient

    client = MlflowClient(f"sqlite:///{root}/results/mlflow/mlflow.db")
    for name in ("giwt-data", "giwt-train"):
        exp = client.get_experiment_by_name(name)
        assert exp is not None, name
        runs = client.search_runs([exp.experiment_id], "tags.profile = 'tiny'")
        assert runs, name
        if name == "giwt-train":
            assert all("test_acc" in r.data.metrics for r in runs), name
            assert {r.data.tags["model"] for r in runs} == set(models)
    ids = [e.experiment_id for e in client.search_experiments()]
    failed = client.search_runs(ids, "attributes.status = 'FAILED'")
    assert not failed, [(r.info.experiment_id, r.info.run_name) for r in failed]
    return client


def profile_defaults():
    """The default resources profiles/slurm asks for every job without per-rule sizes."""
    return yaml.safe_load((PROFILE / "config.yaml").read_text())["default-resources"]


def time_limit(minutes):
    """A runtime in minutes as sacct's Timelimit (``HH:MM:00``)."""
    return f"{minutes // 60:02d}:{minutes % 60:02d}:00"


def train_resources():
    """What the profile's `train` entry asks, capped to the one node (CPUs, half its memory);
    the GPU as the profile asks when the node advertises a GPU gres, none otherwise
    (GIWT_SLURM_GPUS=0).
    """
    train = yaml.safe_load((PROFILE / "config.yaml").read_text())["set-resources"]["train"]
    cpus, mem, gres = subprocess.run(
        ["sinfo", "-h", "-N", "-p", PARTITION, "-o", "%c %m %G"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()[:3]
    return {
        "cpus_per_task": min(train["cpus_per_task"], int(cpus)),
        "mem_mb": min(train["mem_mb"], int(mem) // 2),
        "gpu": train["gpu"] if "gpu" in gres else 0,
        "runtime": train["runtime"],
    }


def sub_dag():
    """The part of the tiny DAG run on the cluster, its paths as workflow/rules/*.smk name them:
    the data stage of the dataset whose GIWT checkpoint feeds the t-SNE figure (report
    tsne_checkpoint_data), a CNN and that GIWT trained on it, and the report chain that reads
    the GIWT checkpoint (tsne_features, then the tsne figure). File targets only, so the test
    does not depend on how many training jobs the `train` rule makes per seed.
    """
    from giwt.config import compose_cfg, fov_tag

    cfg = compose_cfg(["profile=tiny"])
    data, seed = cfg.report.tsne_checkpoint_data, cfg.trainer.seeds[0]
    fov = fov_tag(cfg.sensor.r_fov)
    run = {m: f"results/runs/train/{data}/{m}/seed{seed}" for m in ("cnn", "giwt")}
    splits = [f"data/datasets/{data}/{fov}/{split}.npz" for split in ("train", "test", "val")]
    targets = [
        *splits,
        f"{run['cnn']}/metrics.json",
        f"{run['giwt']}/metrics.json",
        "results/figures/tsne.pdf",
        "results/figures/tsne.png",
    ]
    return {
        "targets": targets,
        "outputs": [*targets, f"{run['giwt']}/checkpoint.pt", "results/figures/tsne_features.npz"],
        "models": set(run),
        "cnn_metrics": f"{run['cnn']}/metrics.json",
        "tsne_checkpoint": f"{run['giwt']}/checkpoint.pt",
        "rules": {
            "mlflow_init",
            "scenes",
            "expert_shard",
            "dataset",
            "train",
            "tsne_features",
            "figure",
        },
    }


@pytest.fixture(scope="module")
def tiny_run(cluster, tmp_path_factory):
    """The sub-DAG of the tiny profile run once on the cluster, the training jobs with the
    profile's GPU request: its directory, output, arguments and sacct jobs.
    """
    root = tmp_path_factory.mktemp("slurm_tiny")
    dag, train = sub_dag(), train_resources()
    # a command-line --set-resources replaces the profile's per-rule block: every other rule
    # gets the default resources
    args = [
        *dag["targets"],
        *FAST_POLL,
        "--set-resources",
        *[f"train:{k}={v}" for k, v in train.items()],
    ]
    since = time.strftime("%Y-%m-%dT%H:%M:%S")
    t0 = time.time()
    out = snakemake_slurm(root, *args)
    wall = time.time() - t0
    text = out.stdout + out.stderr
    (root / "snakemake_slurm.txt").write_text(text)  # kept for the record (wall time below)
    assert out.returncode == 0, text[-5000:]
    (root / "wall_s.txt").write_text(f"{wall:.1f}\n")
    return {
        "root": root,
        "text": text,
        "since": since,
        "jobs": sacct_jobs(root, since),
        "args": args,
        "dag": dag,
        "train": train,
    }


@pytest.mark.slow
class TestPipelineOnSlurm:
    """`snakemake --workflow-profile profiles/slurm <sub-DAG targets> --config profile=tiny` on
    the cluster.
    """

    def test_outputs_and_mlflow(self, tiny_run):
        """Every target and intermediate output of the sub-DAG is there, and MLflow has the
        data and training runs and no failed one.
        """
        root, dag = tiny_run["root"], tiny_run["dag"]
        for rel in dag["outputs"]:
            assert (root / rel).stat().st_size > 0, rel
        metrics = json.loads((root / dag["cnn_metrics"]).read_text())
        assert 0.0 <= metrics["test_acc"] <= 1.0
        check_mlflow(root, dag["models"])

    def test_every_job_completed_in_sacct(self, tiny_run):
        """Each rule's jobs ran on SLURM, as many as Snakemake planned, all COMPLETED; training
        jobs with the CPUs, memory, GPU and time limit asked for `train`, every other job
        with the profile's default resources and no GPU.
        """
        planned = job_stats(tiny_run["text"])
        assert set(planned) == tiny_run["dag"]["rules"], planned
        jobs = tiny_run["jobs"]
        ran = {}
        for job in jobs:
            ran[job["rule"]] = ran.get(job["rule"], 0) + 1
        assert ran == planned
        assert all(j["State"] == "COMPLETED" for j in jobs), [
            (j["JobID"], j["rule"], j["State"]) for j in jobs if j["State"] != "COMPLETED"
        ]
        default, train = profile_defaults(), tiny_run["train"]
        for job in jobs:
            want = train if job["rule"] == "train" else {**default, "gpu": 0}
            req = tres(job["ReqTRES"])
            assert req["cpu"] == str(want["cpus_per_task"]), job
            assert req["mem"] == f"{want['mem_mb']}M", job
            assert req.get("gres/gpu") == (str(want["gpu"]) if want["gpu"] else None), job
            assert job["Timelimit"] == time_limit(want["runtime"]), job

    def test_gpu_request_reaches_slurm(self, tiny_run):
        """The training jobs asked SLURM for the GPU the profile sets (sacct shows gres/gpu
        requested and allocated); the cluster's GPU is a placeholder, so they trained on the
        CPU. Only CPUs and memory are capped to the node.
        """
        profile = yaml.safe_load((PROFILE / "config.yaml").read_text())
        assert profile["set-resources"]["train"]["gpu"] >= 1
        train = tiny_run["train"]
        if not train["gpu"]:
            pytest.skip("the cluster has no GPU gres (GIWT_SLURM_GPUS=0)")
        jobs = [j for j in tiny_run["jobs"] if j["rule"] == "train"]
        assert jobs
        for job in jobs:
            assert job["State"] == "COMPLETED", job
            assert tres(job["ReqTRES"]).get("gres/gpu") == str(train["gpu"]), job
            assert tres(job["AllocTRES"]).get("gres/gpu") == str(train["gpu"]), job
            assert tres(job["ReqTRES"])["cpu"] == str(train["cpus_per_task"]), job
            assert job["Timelimit"] == time_limit(train["runtime"]), job

    def test_failure_is_reported_and_resume_redoes_only_the_rest(self, tiny_run):
        """A job made to fail on purpose (its input corrupted): Snakemake names the rule, its
        log and the SLURM job id, the independent job of that run still finishes (-k), and the
        rerun after the fix runs only the failed job and what depends on it.
        """
        root, dag, args = tiny_run["root"], tiny_run["dag"], tiny_run["args"]
        victim = root / dag["tsne_checkpoint"]
        good = victim.read_bytes()
        victim.write_bytes(b"not a checkpoint")  # in this sub-DAG only tsne_features reads it
        independent = root / dag["cnn_metrics"]
        independent.unlink()  # the CNN's training reruns: it does not depend on tsne_features
        since = time.strftime("%Y-%m-%dT%H:%M:%S")
        # one job at a time, the failing chain first: the CNN's training is submitted after
        # the failure, which only -k does (without it Snakemake submits nothing more)
        out = snakemake_slurm(
            root,
            "--prioritize",
            "results/figures/tsne.pdf",
            "--jobs",
            "1",
            "-k",
            "--retries",
            "0",
            *args,
        )
        text = out.stdout + out.stderr
        assert out.returncode != 0, text[-3000:]
        assert set(job_stats(text)) == {"train", "tsne_features", "figure"}, text[-3000:]
        jobs = sacct_jobs(root, since)
        [failed] = [j for j in jobs if j["State"] != "COMPLETED"]
        assert failed["rule"] == "tsne_features" and failed["State"] == "FAILED", failed
        error = text[text.index("Error in rule tsne_features") :]
        assert f"SLURM-job '{failed['JobID']}' failed" in error, error[:2000]
        assert "logs/report/tsne_features.log" in error, error[:2000]
        assert f"slurm_logs/rule_tsne_features/{failed['JobID']}.log" in error, error[:2000]
        log = (root / "logs/report/tsne_features.log").read_text()
        assert "Error" in log and "checkpoint" in log, log[-2000:]
        # the CNN's training ran in the failing run and stays done; the figure that needs the
        # failed job's output was never submitted
        [done] = [j for j in jobs if j["State"] == "COMPLETED"]
        assert done["rule"] == "train" and done["Submit"] >= failed["End"], jobs
        assert 0.0 <= json.loads(independent.read_text())["test_acc"] <= 1.0
        victim.write_bytes(good)  # the fix
        since = time.strftime("%Y-%m-%dT%H:%M:%S")
        out = snakemake_slurm(root, *args)
        text = out.stdout + out.stderr
        assert out.returncode == 0, text[-3000:]
        rerun = job_stats(text)
        assert set(rerun) == {"tsne_features", "figure"}, rerun
        jobs = sacct_jobs(root, since)
        assert {j["rule"] for j in jobs} == set(rerun)
        assert all(j["State"] == "COMPLETED" for j in jobs), jobs
        for rel in dag["outputs"]:
            assert (root / rel).stat().st_size > 0, rel
        check_mlflow(root, dag["models"])


@pytest.mark.slow
def test_hydra_multirun_through_submitit(tiny_run):
    """`python -m giwt.train -m hydra/launcher=slurm model=cnn,giwt data=ds1 profile=tiny` on
    the cluster (sized to the node): both runs finish as SLURM jobs, their metrics files
    exist, and both are in MLflow with the sweep's group tag.
    """
    root = tiny_run["root"]
    since = time.strftime("%Y-%m-%dT%H:%M:%S")
    cmd = [
        sys.executable,
        "-m",
        "giwt.train",
        "-m",
        "hydra/launcher=slurm",
        "model=cnn,giwt",
        "data=ds1",
        "profile=tiny",
        f"hydra.launcher.partition={PARTITION}",
        "hydra.launcher.cpus_per_task=1",
        "hydra.launcher.mem_gb=4",
        "hydra.launcher.gpus_per_node=0",
        f"hydra.launcher.account={ACCOUNT}",
    ]
    out = subprocess.run(
        cmd, cwd=root, env=slurm_env(root), capture_output=True, text=True, timeout=1800
    )
    assert out.returncode == 0, (out.stdout + out.stderr)[-4000:]
    sweep = root / "results" / "runs" / "multirun"
    for model in ("cnn", "giwt"):
        [path] = [p for p in sweep.glob("*/metrics.json") if f"model={model}" in p.parent.name]
        assert 0.0 <= json.loads(path.read_text())["test_acc"] <= 1.0, path
    jobs = settled_jobs(root, since)
    assert len(jobs) == 2 and {j["State"] for j in jobs} == {"COMPLETED"}, jobs
    from mlflow import MlflowClient

    client = MlflowClient(f"sqlite:///{root}/results/mlflow/mlflow.db")
    exp = client.get_experiment_by_name("giwt-train")
    runs = client.search_runs([exp.experiment_id], f"tags.group = 'multirun:{sweep}'")
    assert sorted(r.data.tags["model"] for r in runs) == ["cnn", "giwt"]
    assert all(r.info.status == "FINISHED" for r in runs)


class TestBadInput:
    """Refused with a clear message before any job is submitted."""

    @pytest.mark.parametrize(
        "var,field", [("GIWT_SLURM_ACCOUNT", "account"), ("GIWT_SLURM_PARTITION", "partition")]
    )
    @pytest.mark.slow  # needs the live cluster (CI runs it; the developer loop does not)
    def test_missing_account_or_partition(self, cluster, tmp_path, var, field):
        """No account (or partition) variable: the message names it; nothing submitted."""
        env = slurm_env(tmp_path)
        env.pop(var)
        since = time.strftime("%Y-%m-%dT%H:%M:%S")
        out = snakemake_slurm(tmp_path, "all", *CPU_ONLY, env=env, timeout=600)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and f"the SLURM {field} is not set" in text, text[-3000:]
        assert var in text
        assert not sacct_jobs(tmp_path, since)
        assert not (tmp_path / "results").exists()

    @pytest.mark.slow  # needs the live cluster (CI runs it; the developer loop does not)
    @pytest.mark.parametrize(
        "var,value,words",
        [
            (
                "GIWT_SLURM_ACCOUNT",
                "nosuchaccount",
                "slurm_account='nosuchaccount' is not an account",
            ),
            (
                "GIWT_SLURM_PARTITION",
                "nosuchpart",
                "slurm_partition='nosuchpart' is not a partition",
            ),
        ],
    )
    def test_unknown_account_or_partition(self, cluster, tmp_path, var, value, words):
        """An account (or partition) the cluster does not know: named, nothing submitted."""
        since = time.strftime("%Y-%m-%dT%H:%M:%S")
        out = snakemake_slurm(
            tmp_path, "all", *CPU_ONLY, env=slurm_env(tmp_path, **{var: value}), timeout=600
        )
        text = out.stdout + out.stderr
        assert out.returncode != 0 and words in text, text[-3000:]
        assert not sacct_jobs(tmp_path, since)

    @pytest.mark.slow  # needs the live cluster (CI runs it; the developer loop does not)
    @pytest.mark.parametrize(
        "key,daemon", [("SlurmctldPort", "slurmctld"), ("AccountingStoragePort", "slurmdbd")]
    )
    def test_cluster_not_running(self, cluster, tmp_path, key, daemon):
        """A cluster whose controller (or accounting daemon) does not answer: the clients are
        pointed at a port where nothing listens; the message names the daemon.
        """
        conf = Path("/etc/slurm/slurm.conf").read_text()
        conf = re.sub(rf"^{key}=\d+", f"{key}=6897", conf, flags=re.M)
        (tmp_path / "slurm.conf").write_text(conf)
        env = slurm_env(tmp_path, SLURM_CONF=str(tmp_path / "slurm.conf"))
        out = snakemake_slurm(tmp_path, "all", *CPU_ONLY, env=env, timeout=600)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and f"{daemon} does not answer" in text, text[-3000:]
        assert "cluster.sh up" in text
        assert not (tmp_path / "results").exists()

    def test_plugin_not_installed(self, tmp_path):  # needs no cluster
        """profiles/slurm with the executor plugin hidden from Snakemake's plugin discovery:
        Snakemake refuses the `slurm` executor before parsing the workflow.
        """
        code = (
            "import pkgutil, sys\n"
            "orig = pkgutil.iter_modules\n"
            "pkgutil.iter_modules = lambda *a, **k: (m for m in orig(*a, **k) if not "
            "m.name.startswith('snakemake_executor_plugin_slurm'))\n"
            "from snakemake.cli import main\n"
            "sys.argv = ['snakemake'] + sys.argv[1:]\n"
            "main()\n"
        )
        cmd = [
            sys.executable,
            "-c",
            code,
            "-s",
            str(ROOT / "Snakefile"),
            "-d",
            str(tmp_path),
            "--workflow-profile",
            str(PROFILE),
            "all",
            "--config",
            "profile=tiny",
        ]
        out = subprocess.run(
            cmd, cwd=tmp_path, env=slurm_env(tmp_path), capture_output=True, text=True, timeout=300
        )
        assert out.returncode != 0
        assert "invalid choice: 'slurm'" in out.stderr, out.stderr[-2000:]
        assert not (tmp_path / "results").exists() and not (tmp_path / "data").exists()

    def test_status_names_stopped_daemons(self, tmp_path):
        """`cluster.sh status` on a cluster directory nothing runs from: every daemon is
        reported not running and the status fails.
        """
        require_slurm()
        out = subprocess.run(
            [str(CLUSTER_SH), "status"],
            capture_output=True,
            text=True,
            env=dict(os.environ, GIWT_SLURM_DIR=str(tmp_path)),
            timeout=120,
        )
        assert out.returncode == 3
        for daemon in ("mariadbd", "slurmdbd", "slurmctld", "slurmd"):
            assert f"{daemon}: not running" in out.stdout, out.stdout

    @pytest.mark.slow  # needs the live cluster (CI runs it; the developer loop does not)
    def test_up_refuses_a_foreign_config(self, cluster, tmp_path):
        """A second `cluster.sh up` from another directory finds /etc/slurm holding links it
        did not make: it refuses, starting nothing, and the running cluster still answers.
        """
        out = subprocess.run(
            [str(CLUSTER_SH), "up"],
            capture_output=True,
            text=True,
            env=dict(os.environ, GIWT_SLURM_DIR=str(tmp_path)),
            timeout=120,
        )
        assert out.returncode != 0 and "is not cluster.sh's link" in out.stderr, out.stderr
        assert not list((tmp_path / "run").glob("*.pid"))
        assert subprocess.run(["scontrol", "ping"], capture_output=True, text=True).returncode == 0
