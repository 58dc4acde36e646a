"""The Snakemake workflow: lint, dry runs, bad config, and one tiny end-to-end run."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
from conftest import job_counts, snakemake

ROOT = Path(__file__).resolve().parents[1]


def _field(block: str, name: str) -> str:
    """The value of a ``name:`` line in one job's listing of a dry run ('' when absent)."""
    found = re.search(rf"^\s+{name}: (.*)$", block, flags=re.M)
    return found.group(1).strip() if found else ""


class TestWorkflowStatic:
    """Parse-time checks: lint, dry runs, config validation."""

    def test_lint_only_conda(self, tmp_path, repo_env):
        """--lint reports nothing but the waived conda/container lint."""
        out = snakemake(["--lint"], tmp_path, repo_env)
        lints = [
            line
            for line in out.stdout.splitlines() + out.stderr.splitlines()
            if line.startswith("    * ")
        ]
        assert lints, out.stdout + out.stderr  # the conda lint is expected on every rule
        assert all("conda environment or container" in line for line in lints), lints

    @pytest.mark.parametrize(
        "profile",
        [
            "tiny",
            pytest.param("quick", marks=pytest.mark.slow),
            pytest.param("study", marks=pytest.mark.slow),
            pytest.param("paper", marks=pytest.mark.slow),
        ],
    )
    def test_dry_run(self, tmp_path, repo_env, tiny_dry_run, profile):
        """Every profile resolves its DAG (tiny in the developer loop, the others slow)."""
        if profile == "tiny":  # the session's shared dry run, which checks its status
            tiny_dry_run("all")
            return
        out = snakemake(["-n", "-q", "--config", f"profile={profile}"], tmp_path, repo_env)
        assert out.returncode == 0, out.stderr[-3000:]

    def test_dagger_chain_dry_run(self, tmp_path, repo_env):
        """`dagger` chains planner-key-point data into data.dagger_rounds rounds of roll-out,
        label and retrain on both task pools, for every model that eval.policies lists with a
        planner-data or DAgger policy.

        See docs/design.md#planner-key-points and docs/design.md#dagger.
        """
        policies = "[left,right,giwt,cnn_dagger,giwt_best_planner,giwt_best_dagger,astar]"
        out = snakemake(
            [
                "-n",
                "dagger",
                "--config",
                "profile=tiny",
                f"overrides=['data.dagger_rounds=2','eval.policies={policies}']",
            ],
            tmp_path,
            repo_env,
        )
        assert out.returncode == 0, out.stderr[-3000:]
        counts = dict(
            line.split()[:2]
            for line in out.stdout.splitlines()
            if line.split()[:1]
            and line.split()[0]
            in ("planner_dataset", "train_planner", "dagger_round", "train_dagger")
        )
        # 6 datasets; 2 pools x the 2 models with a planner or DAgger policy; DAgger for both
        # (a DAgger policy starts from its model's planner-data checkpoint), two rounds each
        assert counts == {
            "planner_dataset": "6",
            "train_planner": "4",
            "dagger_round": "8",
            "train_dagger": "8",
        }, out.stdout[-2000:]

    def test_fusion_is_its_own_target(self, tiny_dry_run):
        """`fusion` builds the neighbour-strata table from the Table I runs; `all` does not.

        See docs/design.md#neighbour-strata.
        """
        fusion = job_counts(tiny_dry_run("fusion"))
        assert fusion["table1_by_neighbours"] == 1 and fusion["fusion"] == 1, fusion
        assert "train" in fusion, fusion
        # the only rollouts: Table II's of the fixed turns that the leave-rule part compares
        from giwt.config import compose_cfg

        cfg = compose_cfg(["profile=tiny"])
        assert fusion["rollout"] == 2 * len(cfg.fusion.leave_rule.policies) * cfg.eval.shards
        every = job_counts(tiny_dry_run("all"))
        assert "summary" in every, every
        assert "table1_by_neighbours" not in every and "fusion" not in every, every

    def test_fov_sweep_reads_table1_at_the_default_radius(self, tiny_dry_run):
        """A sweep point that Table I trains alike (the default radius, a Table I dataset,
        model and seed, the same epochs) is read from Table I's run, not trained again; the
        other radii get sweep jobs of their own."""
        from giwt.config import compose_cfg, fov_tag

        cfg = compose_cfg(["profile=tiny"])
        assert cfg.fov.max_epochs == cfg.trainer.max_epochs  # tiny sweeps with Table I's epochs
        assert float(cfg.sensor.r_fov) in [float(r) for r in cfg.fov.radii]
        text = tiny_dry_run("all").stdout
        block = text.split("rule fov_sweep:", 1)[1]
        sweep_inputs = block.split("input:", 1)[1].splitlines()[0].split(", ")
        expected, jobs = [], set()
        for dataset in cfg.fov.datasets:
            for r in cfg.fov.radii:
                for model in cfg.fov.models:
                    for seed in cfg.fov.seeds:
                        if float(r) == float(cfg.sensor.r_fov):
                            run = f"results/runs/train/{dataset}/{model}/seed{seed}"
                        else:
                            run = f"results/runs/fov/{dataset}/{fov_tag(r)}/{model}/seed{seed}"
                            jobs.add(f"dataset={dataset}, fov={fov_tag(r)}, model={model}")
                        expected.append(f"{run}/metrics.json")
        assert sorted(s.strip() for s in sweep_inputs) == sorted(expected)
        listed = {
            job.split("wildcards:", 1)[1].splitlines()[0].strip()
            for job in text.split("rule fov_train:")[1:]
        }
        assert listed == jobs
        assert job_counts(tiny_dry_run("all"))["fov_train"] == len(jobs)

    def test_the_longest_chain_is_scheduled_first(self, tmp_path, repo_env):
        """The chain that ends the run (the ablation's data, the ablation, the choice of
        giwt_best, the planner key points, DAgger) carries a scheduling priority, every
        other job none: the other jobs then fill the second core beside it."""
        from giwt.config import compose_cfg, fov_tag

        cfg = compose_cfg(["profile=tiny"])
        out = snakemake(["-n", "--verbose", "--config", "profile=tiny"], tmp_path, repo_env)
        assert out.returncode == 0, out.stderr[-3000:]
        jobs = []  # (rule, wildcards, priority) of each job the dry run lists
        for block in re.split(r"^(?:local)?(?:rule|checkpoint) ", out.stdout, flags=re.M)[1:]:
            rule = block.split(":", 1)[0]
            wildcards = dict(re.findall(r"(\w+)=([^,\s]+)", _field(block, "wildcards")))
            jobs.append((rule, wildcards, _field(block, "priority")))
        chain = {
            "ablation_train",
            "giwt_choice",
            "planner_shard",
            "planner_dataset",
            "train_planner",
            "dagger_round",
            "train_dagger",
        }
        data = {"scenes", "expert_shard", "dataset"}
        default = fov_tag(cfg.sensor.r_fov)
        assert {rule for rule, _, _ in jobs} >= chain | data
        for rule, wildcards, priority in jobs:
            on_chain = rule in chain or (
                rule in data
                and wildcards["dataset"] == cfg.report.ablation.data
                and wildcards.get("fov", default) == default
            )
            assert priority == ("10" if on_chain else ""), (rule, wildcards, priority)

    def test_unknown_profile(self, tmp_path, repo_env):
        """An unknown profile is refused before any job runs, naming the known ones."""
        from giwt.config import available_profiles

        out = snakemake(["-n", "--config", "profile=huge"], tmp_path, repo_env)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and "huge" in text
        assert all(name in text for name in available_profiles()), text[-2000:]
        assert not (tmp_path / "data").exists()

    @pytest.mark.parametrize(
        "override, field",
        [
            ("sensor.beams=4", "sensor.beams"),
            ("planner.theta_0=120", "planner.theta_0"),
            ("model.feature_dim=0", "model.feature_dim"),
        ],
    )
    def test_bad_override(self, tmp_path, repo_env, override, field):
        """A bad value in any section (planner included) is refused at parse time, naming
        the field, before any job runs.
        """
        out = snakemake(["-n", "all", "--config", f"overrides=[{override}]"], tmp_path, repo_env)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and field in text and "ConfigError" in text, text[-2000:]
        assert not (tmp_path / "data").exists() and "Building DAG" not in text

    def test_unknown_config_key(self, tmp_path, repo_env):
        """A Snakemake config key outside the JSON schema is refused."""
        out = snakemake(["-n", "--config", "epochs=3"], tmp_path, repo_env)
        assert out.returncode != 0 and "epochs" in out.stdout + out.stderr

    def test_report_annotations(self):
        """Every table CSV and the figure rule are annotated for `snakemake --report` with a
        caption; the figure caption comes from the registry.
        """
        rules = "".join(p.read_text() for p in (ROOT / "workflow" / "rules").glob("*.smk"))
        for name in ("figure", "table1", "table2", "table3"):
            assert f'caption="../report/{name}.rst"' in rules, name
            assert (ROOT / "workflow" / "report" / f"{name}.rst").read_text().strip()
        assert "snakemake.params.caption" in (ROOT / "workflow/report/figure.rst").read_text()

    def test_every_config_rule_has_declared_digest(self):
        """Every rule that composes a config (an ``overrides`` param) has a ``digest``
        built from declared reads, never from a hand list of sections.
        """
        for path in (ROOT / "workflow" / "rules").glob("*.smk"):
            for block in path.read_text().split("\nrule ")[1:]:
                name = block.split(":")[0]
                if "overrides=" in block:
                    assert any(
                        f"digest={helper}" in block
                        for helper in ("get_digest(", "get_task_digest(", "get_figure_digest")
                    ), (path.name, name)
                assert "get_config_digest" not in block

    def test_source_reads_match_the_decorators(self):
        """The reads each rule's digest takes from the entry point's source (the workflow
        parses without importing torch) are exactly what the imported ``@reads`` records.
        """
        import importlib
        import re

        from giwt.config import declared_reads

        rules = "".join(p.read_text() for p in (ROOT / "workflow" / "rules").glob("*.smk"))
        entries = sorted(set(re.findall(r'get_digest\("([\w.]+:\w+)"', rules)))
        assert len(entries) >= 15, entries
        for entry in entries:
            module, _, name = entry.partition(":")
            imported = getattr(importlib.import_module(module), name).config_reads
            assert declared_reads(entry) == imported, entry

    def test_source_reads_refuse_a_missing_declaration(self):
        """An entry point without ``@reads``, or one that does not exist, is named."""
        from giwt.config import ConfigError, declared_reads

        with pytest.raises(ConfigError, match="declares no config reads"):
            declared_reads("giwt.sim.evaluate:policy_metrics")
        with pytest.raises(ConfigError, match="defines no function nosuch"):
            declared_reads("giwt.sim.evaluate:nosuch")

    def test_pdf_without_latexmk(self, tmp_path, repo_env):
        """Asking for the paper PDF without latexmk fails before any job, naming latexmk;
        `all` then still resolves (it builds main.tex and says it skips the PDF).
        """
        env = dict(repo_env, GIWT_LATEXMK="latexmk-that-is-not-installed")
        out = snakemake(["-n", "results/paper/main.pdf", "--config", "profile=tiny"], tmp_path, env)
        text = out.stdout + out.stderr
        assert out.returncode != 0 and "latexmk" in text, text[-3000:]
        assert not (tmp_path / "results").exists()
        out = snakemake(["-n", "--config", "profile=tiny"], tmp_path, env)
        assert out.returncode == 0, (out.stdout + out.stderr)[-3000:]
        assert "skips compiling" in out.stdout + out.stderr


# ----------------------------------------------------------------------- rerun triggers
#: One changed value per config section (file under conf/, key, new value) and the rules
#: whose params change first: a job whose upstream job reruns anyway shows that reason
#: instead, so each set holds the most upstream readers of the value.
#: Rule groups that read the same sections. A job whose inputs another rerun job rewrites is
#: reported with that reason, not its params, so the rules below a rerun do not show: the
#: DAgger rounds follow the planner shards, and at tiny the planner-data and DAgger
#: trainings are giwt_best's, which follow the ablation's choice.
ROLLOUTS = {"rollout", "arena_rollout"}
PLANNER_DATA = {"planner_shard"}
TRAINING = {"train", "train_pool", "fov_train", "ablation_train"}
RERUNS = [
    ("world/default.yaml", "mix_box_prob", "0.4", {"scenes", "eval_scenes", "arena_scenes"}),
    ("robot/default.yaml", "a_max", "0.6", {"scenes", "eval_scenes", "arena_scenes"}),
    ("task/default.yaml", "goal_jitter", "0.2", {"scenes", "eval_scenes", "arena_scenes"}),
    # the planner-key-point data roll DHbug out on the datasets' maps
    ("sensor/default.yaml", "height", "0.25", {"expert_shard", *ROLLOUTS, *PLANNER_DATA}),
    ("comm/default.yaml", "require_los", "false", {"expert_shard", *ROLLOUTS, *PLANNER_DATA}),
    # labels of the rollouts go through the expert too
    ("expert/default.yaml", "label_dist", "1.1", {"expert_shard", *ROLLOUTS, *PLANNER_DATA}),
    ("data/default.yaml", "splits", "[2, 2, 1]", {"dataset", "planner_dataset"}),
    ("data/default.yaml", "batch_size", "32", TRAINING),
    ("model/shared/turnnet.yaml", "mapper_hidden", "8", TRAINING),
    ("trainer/default.yaml", "lr", "2.0e-3", TRAINING),
    ("planner/default.yaml", "k", "1.1", {*ROLLOUTS, *PLANNER_DATA}),
    ("sim/default.yaml", "max_time", "200.0", {*ROLLOUTS, *PLANNER_DATA}),
    ("eval/default.yaml", "trajectories", "2", ROLLOUTS),
    ("eval/default.yaml", "seed", "900000001", {"eval_scenes"}),
    # bootstrap and table sizes are read by the tables only: no episode reruns
    ("report/default.yaml", "table3_policies", "[left, right, giwt]", {"rollout_tables"}),
    ("report/default.yaml", "tsne_perplexity", "20", {"figure:tsne"}),
    # the ablation's choice is its own rule, which reads no bootstrap: giwt_best stays
    (
        "profile/tiny.yaml",
        "  bootstrap",
        "201",
        {"table1", "giwt_ablation", "rollout_tables", "table4"},
    ),
    ("profile/tiny.yaml", "  max_epochs", "3", {"fov_train"}),  # fov.max_epochs (last one)
    ("logger/mlflow.yaml", "enabled", "false", set()),  # bookkeeping: nothing reruns
]


def _set_value(path: Path, key: str, value: str) -> None:
    """Replace the value of the last ``key:`` line of a YAML file (its comment kept)."""
    lines = path.read_text().splitlines()
    hits = [k for k, line in enumerate(lines) if re.match(rf"^{key}:", line)]
    assert hits, (path, key)
    k = hits[-1]
    lines[k] = re.sub(rf"^({key}:\s*)([^#]*?)(\s*(#.*)?)$", rf"\g<1>{value}\g<3>", lines[k])
    path.write_text("\n".join(lines) + "\n")


def _params_reruns(text: str) -> set[str]:
    """Rules of a dry run whose reason is changed params (figure:<name> for figures)."""
    found, rule = set(), None
    for line in text.splitlines():
        if line.startswith(("rule ", "localrule ", "checkpoint ")):
            rule = line.split()[1].rstrip(":")
        elif rule and line.strip().startswith("reason:") and "Params have changed" in line:
            found.add(rule)
        elif rule == "figure" and line.strip().startswith("wildcards:") and "figure" in found:
            found.discard("figure")
            found.add("figure:" + line.split("figure=")[1].split(",")[0].strip())
    return found


@pytest.fixture(scope="module")
def touched(tmp_path_factory):
    """A tiny-profile work directory whose every output exists and is recorded (``--touch``)
    with its params, and a private copy of conf/ that the workflow reads.
    """
    root = tmp_path_factory.mktemp("touched")
    work, conf = root / "work", root / "conf"
    work.mkdir()
    shutil.copytree(ROOT / "conf", conf)
    env = dict(os.environ, GIWT_ROOT=str(work), GIWT_CONF_DIR=str(conf))
    summary = snakemake(["--summary", "--config", "profile=tiny"], work, env)
    assert summary.returncode == 0, summary.stderr[-3000:]
    for row in summary.stdout.splitlines()[1:]:
        path, _, rule = row.split("\t")[:3]
        target = work / path
        if rule in ("scenes", "eval_scenes", "arena_scenes", "dagger_round"):  # directory()
            target.mkdir(parents=True, exist_ok=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            target.touch()
    # --forceall: every job is touched, so every job's params are recorded
    out = snakemake(["--touch", "--forceall", "-j1", "--config", "profile=tiny"], work, env)
    assert out.returncode == 0, out.stderr[-3000:]
    return work, conf, env


@pytest.mark.slow
@pytest.mark.parametrize(
    "file, key, value, expected",
    RERUNS,
    ids=[f"{f.split('/')[0]}.{k.strip()}" for f, k, _, _ in RERUNS],
)
def test_rerun_exactly_the_readers(touched, file, key, value, expected):
    """A changed value in conf/ reruns exactly the rules whose entry points declare it."""
    work, conf, env = touched
    base = snakemake(["-n", "--rerun-triggers", "params", "--config", "profile=tiny"], work, env)
    assert base.returncode == 0 and "Nothing to be done" in base.stdout + base.stderr
    path = conf / file
    original = path.read_text()
    try:
        _set_value(path, key, value)
        assert path.read_text() != original
        out = snakemake(["-n", "--rerun-triggers", "params", "--config", "profile=tiny"], work, env)
        assert out.returncode == 0, out.stderr[-3000:]
        assert _params_reruns(out.stdout) == expected, out.stdout[-4000:]
    finally:
        path.write_text(original)


@pytest.mark.slow
def test_figures_target_from_saved_results(touched):
    """`figures` with the report rules forced redraws every table and figure and runs no
    experiment.
    """
    work, _, env = touched
    out = snakemake(
        [
            "-n",
            "figures",
            "--forcerun",
            "figure",
            "table1",
            "rollout_tables",
            "fov_sweep",
            "--config",
            "profile=tiny",
        ],
        work,
        env,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    stats = out.stdout.split("Job stats:")[1].split("total")[0]
    ran = {line.split()[0] for line in stats.splitlines()[3:] if line.strip()}
    assert ran == {"figure", "table1", "rollout_tables", "fov_sweep", "figures"}, ran


@pytest.mark.slow
def test_one_task_map_count_reruns_that_task_only(touched):
    """A changed per-task map count reruns that task's evaluation maps and rollouts only.

    The other task's maps and rollouts stay as they are.
    """
    work, conf, env = touched
    path = conf / "profile" / "tiny.yaml"
    original = path.read_text()
    try:
        _set_value(path, "  maps_per_task", "{I: 4, II: 3}")  # tiny runs 3 maps per task
        out = snakemake(["-n", "--rerun-triggers", "params", "--config", "profile=tiny"], work, env)
        assert out.returncode == 0, out.stderr[-3000:]
        assert _params_reruns(out.stdout) == {"eval_scenes"}, out.stdout[-4000:]
        tasks = {rule: set() for rule in ("eval_scenes", "rollout")}
        rule = None
        for line in out.stdout.splitlines():
            if line.startswith(("rule ", "localrule ")):
                rule = line.split()[1].rstrip(":")
            elif rule in tasks and line.strip().startswith("wildcards:"):
                tasks[rule].add(line.split("task=")[1].split(",")[0].strip())
        assert tasks == {"eval_scenes": {"I"}, "rollout": {"I"}}, out.stdout[-4000:]
    finally:
        path.write_text(original)
