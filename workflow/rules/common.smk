# Config and helpers of the workflow (STYLE 3): the Hydra config is composed once at parse
# time; rules get their parameters as Hydra override strings, never as a second copy.
import os
import shlex
import sys

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from giwt.config import compose_cfg, fov_tag
from giwt.report.paper import latexmk_path


validate(config, schema="../schemas/config.schema.yaml")


include: "../slurm/preflight.smk"


def get_base_overrides():
    """Hydra overrides every job receives: the profile and the user's extra overrides."""
    base = [f"profile={config['profile']}"] if "profile" in config else []
    return base + list(config.get("overrides", []))


CFG = compose_cfg(get_base_overrides())
DATA = os.path.relpath(CFG.paths.data_dir)
RESULTS = os.path.relpath(CFG.paths.results_dir)
LOGS = os.path.relpath(CFG.paths.log_dir)
RUNS = os.path.relpath(CFG.paths.output_dir)
MLFLOW_READY = f"{os.path.relpath(CFG.paths.mlflow_dir)}/.initialized"
DATASETS = list(CFG.data.catalog)


wildcard_constraints:
    dataset="ds[0-9]+",
    fov=r"r[0-9]+\.[0-9]",
    shard=r"[0-9]+",
    split="train|test|val",
    model="cnn|sage|gat|giwt",
    data="ds[0-9]+|task[0-9]+",
    seed=r"[0-9]+",
    task="I|II",
    policy="|".join(CFG.eval.policies),


def get_fov_tag(r_fov=None):
    """Directory tag of a perception radius, e.g. ``r2.5``."""
    return fov_tag(CFG.sensor.r_fov if r_fov is None else r_fov)


def get_config_digest(*keys):
    """A digest of resolved config values (sections like ``world`` or dotted keys like
    ``data.scenes``): as a rule param it makes Snakemake rerun the rule when those values
    change in conf/ (params are a rerun trigger)."""
    import hashlib
    import json

    from omegaconf import OmegaConf

    def value(key):
        v = OmegaConf.select(CFG, key)
        return OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v

    blob = json.dumps({k: value(k) for k in keys}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def get_overrides(*extra):
    """Override strings for one job: the base ones plus rule-specific ones."""
    return get_base_overrides() + list(extra)


def get_fov_overrides(wildcards):
    """Overrides of a job keyed by a dataset and perception-radius wildcard."""
    return get_overrides(f"sensor.r_fov={wildcards.fov[1:]}")


def get_expert_shards(wildcards):
    """All expert shard files of one dataset at one perception radius."""
    return expand(
        f"{DATA}/expert/{{dataset}}/{{fov}}/shard{{shard}}.npz",
        dataset=wildcards.dataset,
        fov=wildcards.fov,
        shard=range(CFG.data.shards),
    )


def get_split_files(datasets, fov_dir):
    """The train/test/val files of the given datasets in one ``r<r_fov>`` directory."""
    return expand(
        f"{DATA}/datasets/{{dataset}}/{{fov}}/{{split}}.npz",
        dataset=datasets,
        fov=fov_dir,
        split=["train", "test", "val"],
    )


def get_shell_args(args):
    """Hydra CLI arguments quoted for a rule's shell command."""
    return " ".join(shlex.quote(a) for a in args)


def get_dataset_files(fov=None):
    """The split files of all six datasets at a perception radius."""
    return get_split_files(DATASETS, get_fov_tag(fov))


def get_pool(name):
    """The datasets a training set pools: a pool's members, or the dataset itself."""
    return list(CFG.data.pools[name]) if name in CFG.data.pools else [name]


def get_train_inputs(wildcards):
    """The three split files of every dataset pooled by the ``data`` wildcard."""
    return get_split_files(get_pool(wildcards.data), get_fov_tag())


def get_train_overrides(wildcards, output):
    """Hydra CLI arguments of one training run, quoted for the shell."""
    args = get_overrides(
        f"data={wildcards.data}",
        f"model={wildcards.model}",
        f"seed={wildcards.seed}",
        f"trainer.group=workflow-{CFG.profile}",
        f"hydra.run.dir={os.path.dirname(output.metrics)}",
    )
    return get_shell_args(args)


def get_table1_metrics():
    """Metrics of every model on every dataset and seed of the profile (Table I)."""
    return expand(
        f"{RUNS}/train/{{data}}/{{model}}/seed{{seed}}/metrics.json",
        data=DATASETS,
        model=list(CFG.report.models),
        seed=list(CFG.trainer.seeds),
    )


TASK_POOLS = {"I": "task1", "II": "task2"}
MODEL_POLICIES = ("cnn", "sage", "gat", "giwt")


def get_policy_checkpoint(wildcards):
    """The per-task pooled checkpoint of a model policy (SPEC 6); none for the others."""
    if wildcards.policy not in MODEL_POLICIES:
        return []
    seed = CFG.trainer.seeds[0]
    return f"{RUNS}/train/{TASK_POOLS[wildcards.task]}/{wildcards.policy}/seed{seed}/checkpoint.pt"


def get_rollout_files(kind):
    """Rollout shard outputs (``jsonl`` episodes or ``json`` trajectories) of every
    policy on both tasks."""
    suffix = ".jsonl" if kind == "jsonl" else "_trajectories.json"
    return expand(
        f"{RUNS}/eval/{{task}}/{{policy}}/shard{{shard}}{suffix}",
        task=list(TASK_POOLS),
        policy=list(CFG.eval.policies),
        shard=range(CFG.eval.shards),
    )


def get_fov_train_inputs(wildcards):
    """The three splits of one dataset built at the sweep radius."""
    return get_split_files([wildcards.dataset], wildcards.fov)


def get_fov_train_overrides(wildcards, output):
    """Hydra CLI arguments of one FOV-sweep training run (an MLflow run of giwt-fov)."""
    args = get_overrides(
        f"data={wildcards.dataset}",
        f"model={wildcards.model}",
        f"seed={wildcards.seed}",
        f"sensor.r_fov={wildcards.fov[1:]}",
        f"trainer.max_epochs={CFG.fov.max_epochs}",
        "trainer.experiment=fov",
        f"trainer.group=fov-{CFG.profile}",
        f"hydra.run.dir={os.path.dirname(output.metrics)}",
    )
    return get_shell_args(args)


def get_fov_metrics():
    """Metrics of every FOV-sweep point."""
    return expand(
        f"{RUNS}/fov/{{dataset}}/{{fov}}/{{model}}/seed{{seed}}/metrics.json",
        dataset=list(CFG.fov.datasets),
        fov=[fov_tag(r) for r in CFG.fov.radii],
        model=list(CFG.fov.models),
        seed=list(CFG.fov.seeds),
    )


FIGURES = ("fov_sweep", "tsne", "ft_hist", "trajectories", "mode_trace", "scene_gallery")


def get_trajectory_files():
    """Trajectory files of the policies drawn in the trajectories figure."""
    return expand(
        f"{RUNS}/eval/{{task}}/{{policy}}/shard0_trajectories.json",
        task=list(TASK_POOLS),
        policy=list(CFG.report.trajectory_policies),
    )


def get_mode_trace_file():
    """The Task I trajectories of the last drawn policy (GIWT by default)."""
    return f"{RUNS}/eval/I/{CFG.report.trajectory_policies[-1]}/shard0_trajectories.json"


def get_gallery_datasets():
    """One Task I dataset per map type A, B, C for the scene gallery."""
    by_type = {}
    for name, entry in CFG.data.catalog.items():
        if entry.task == "I":
            by_type.setdefault(entry.map_type, name)
    return [by_type[t] for t in sorted(by_type)]


def get_tsne_checkpoint():
    """The Table I GIWT checkpoint whose test split feeds the t-SNE figure."""
    return (
        f"{RUNS}/train/{CFG.report.tsne_checkpoint_data}/giwt/"
        f"seed{CFG.trainer.seeds[0]}/checkpoint.pt"
    )


def get_tsne_split():
    """The test split of the t-SNE dataset."""
    return f"{DATA}/datasets/{CFG.report.tsne_checkpoint_data}/{get_fov_tag()}/test.npz"


def get_paper_tables():
    """Every LaTeX table of the paper, in order."""
    return [rules.table1.output.tex, rules.rollout_tables.output.table2, rules.rollout_tables.output.table3]


def get_paper_figures():
    """The PDF of every figure, in the order of FIGURES."""
    return [f"{RESULTS}/figures/{name}.pdf" for name in FIGURES]


def get_manifests():
    """The manifests of the six datasets (their sizes go into the captions)."""
    return expand(
        f"{DATA}/datasets/{{dataset}}/{{fov}}/manifest.json",
        dataset=DATASETS,
        fov=get_fov_tag(),
    )


def has_latexmk():
    """Whether the paper PDF can be compiled here."""
    return latexmk_path() is not None


def get_latexmk(wildcards):
    """Refuse the PDF before any job runs when latexmk is missing (the rule's only
    extra input is the latexmk binary itself)."""
    path = latexmk_path()
    if path is None:
        raise WorkflowError(
            "results/paper/main.pdf needs latexmk, which is not installed: "
            "apt-get install latexmk texlive-latex-recommended (or build main.tex only)"
        )
    return path


def get_final_output():
    """Everything `snakemake all` builds."""
    targets = (
        get_dataset_files()
        + rules.table1.output
        + rules.rollout_tables.output
        + rules.fov_sweep.output
        + get_paper_figures()
        + rules.paper_tex.output
    )
    if has_latexmk():
        targets += rules.paper.output
    else:
        print(
            "latexmk not found: `all` builds results/paper/main.tex but skips compiling "
            "main.pdf (apt-get install latexmk texlive-latex-recommended)",
            file=sys.stderr,
        )
    return targets
