# Config and helpers of the workflow: the Hydra config is composed once at parse
# time; rules get their parameters as Hydra override strings, never as a second copy.
import itertools
import os
import shlex
import sys

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from giwt.config import (compose_cfg, config_digest, data_tag, declared_reads, eval_maps,
                         model_conf_value, parse_data_tag)
from giwt.report.paper import latexmk_path


validate(config, schema="../schemas/config.schema.yaml")


include: "../slurm/preflight.smk"


def get_base_overrides():
    """Hydra overrides every job receives: MLflow runs recorded for the end of the workflow
    (see log_recorded_runs), the profile, and the user's extra overrides (last, so they
    win)."""
    base = ["logger.defer=true"]
    base += [f"profile={config['profile']}"] if "profile" in config else []
    return base + list(config.get("overrides", []))


def log_recorded_runs():
    """Log the MLflow runs that this invocation's jobs recorded (one MLflow import)."""
    from giwt.run_records import log_pending

    if CFG.logger.enabled:
        n = log_pending(CFG)
        if n:
            print(f"MLflow: logged {n} recorded run(s) into {CFG.logger.tracking_uri}",
                  file=sys.stderr)


CFG = compose_cfg(get_base_overrides())
DATA = os.path.relpath(CFG.paths.data_dir)
RESULTS = os.path.relpath(CFG.paths.results_dir)
LOGS = os.path.relpath(CFG.paths.log_dir)
RUNS = os.path.relpath(CFG.paths.output_dir)
MLFLOW_READY = f"{os.path.relpath(CFG.paths.mlflow_dir)}/.initialized"
DATASETS = list(CFG.data.catalog)


from giwt.registry import model_names, model_policies, policy
from giwt.report.figure_registry import FIGURES


wildcard_constraints:
    dataset="ds[0-9]+",
    fov=r"r[0-9]+\.[0-9](?:c[0-9]+\.[0-9]+)?",  # giwt.config.data_tag
    shard=r"[0-9]+",
    split="train|test|val",
    model="|".join(model_names()),
    data="ds[0-9]+|task[0-9]+",
    seed=r"[0-9]+",
    task="I|II",
    policy="|".join(CFG.eval.policies),
    figure="|".join(FIGURES),


def is_rcom_apart():
    """Whether comm.r_com is set apart from sensor.r_fov (by default it follows it)."""
    return float(CFG.comm.r_com) != float(CFG.sensor.r_fov)


def get_fov_tag(r_fov=None):
    """Directory tag of the data at a perception radius (the config's by default): ``r2.5``,
    or ``r2.5c5.0`` where comm.r_com is set apart (giwt.config.data_tag)."""
    r = CFG.sensor.r_fov if r_fov is None else r_fov
    return data_tag(r, CFG.comm.r_com if is_rcom_apart() else r)


def get_tag_overrides(tag):
    """The radii overrides of a data tag: sensor.r_fov and, where the tag names a
    communication radius or the config's does not follow r_fov, comm.r_com (none at the
    default, so the default jobs' params are r_fov's alone)."""
    r_fov, r_com = parse_data_tag(tag)
    extra = [] if r_com is None and not is_rcom_apart() else [f"comm.r_com={r_com or r_fov}"]
    return [f"sensor.r_fov={r_fov}", *extra]


def get_digest(entry, **replace):
    """The rerun digest of a rule: the config values that its entry point ``module:function``
    declares it reads (giwt.config.reads), so a rule reruns exactly when one of them
    changes (params are a rerun trigger). ``replace`` sets dotted keys (given with ``__``
    for dots) the way the rule's own overrides do."""
    keys = declared_reads(entry)
    return config_digest(CFG, keys, {k.replace("__", "."): v for k, v in replace.items()})


def get_task_digest(entry):
    """Per-task rerun digest (jobs keyed by a ``task`` wildcard), as :func:`get_digest`
    with ``eval.maps_per_task`` read as that task's own count: a change of one task's
    number of evaluation maps reruns only that task."""
    return lambda wildcards: get_digest(entry, eval__maps_per_task=eval_maps(CFG, wildcards.task))


def get_figure_digest(wildcards):
    """The rerun digest of one figure: the config keys of its registry entry."""
    return config_digest(CFG, FIGURES[wildcards.figure].config_reads)


def get_overrides(*extra):
    """Override strings for one job: the base ones plus rule-specific ones."""
    return get_base_overrides() + list(extra)


def get_fov_overrides(wildcards):
    """Overrides of a job keyed by a dataset and data-tag wildcard (get_fov_tag)."""
    return get_overrides(*get_tag_overrides(wildcards.fov))


def get_expert_shards(wildcards):
    """All expert shard files of one dataset at one perception radius."""
    return expand(
        rules.expert_shard.output.shard,
        dataset=wildcards.dataset,
        fov=wildcards.fov,
        shard=range(CFG.data.shards),
    )


def get_split_files(datasets, fov_dir):
    """The train/test/val files of the given datasets in one ``r<r_fov>`` directory."""
    out = rules.dataset.output
    return expand([out.train, out.test, out.val], dataset=datasets, fov=fov_dir)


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


#: Scheduling priority of the workflow's longest chain (the ablation's data, the ablation and
#: the choice of giwt_best, then the planner key points and the DAgger rounds that train on
#: it): its jobs start first, so that the other jobs fill the second core beside it rather
#: than the chain running alone at the end.
CHAIN_PRIORITY = 10


def get_chain_data_priority(wildcards):
    """CHAIN_PRIORITY for the scenes and expert data of the ablation's dataset at the
    default radius, where the chain starts (a rule's priority does not pass to the jobs it
    waits on); 0 for the other data jobs."""
    fov = getattr(wildcards, "fov", get_fov_tag())
    on_chain = wildcards.dataset == CFG.report.ablation.data and fov == get_fov_tag()
    return CHAIN_PRIORITY if on_chain else 0


#: One training run's files; a job that trains every seed of a cell writes one set a seed.
TRAIN_METRICS = f"{RUNS}/train/{{data}}/{{model}}/seed{{seed}}/metrics.json"
TRAIN_CHECKPOINT = f"{RUNS}/train/{{data}}/{{model}}/seed{{seed}}/checkpoint.pt"
FOV_METRICS = f"{RUNS}/fov/{{dataset}}/{{fov}}/{{model}}/seed{{seed}}/metrics.json"
FOV_CHECKPOINT = f"{RUNS}/fov/{{dataset}}/{{fov}}/{{model}}/seed{{seed}}/checkpoint.pt"
ABLATION_METRICS = f"{RUNS}/ablation/{{data}}/{{cell}}/seed{{seed}}/metrics.json"
ABLATION_CHECKPOINT = f"{RUNS}/ablation/{{data}}/{{cell}}/seed{{seed}}/checkpoint.pt"


def per_seed(pattern, seeds):
    """``pattern`` expanded over ``seeds``, its other wildcards kept: the outputs of a job
    that trains every seed of one cell in one process (``python -m giwt.train.seeds``)."""
    return expand(pattern, seed=[int(s) for s in seeds], allow_missing=True)


def get_seeds_overrides(seeds, run_root, group, *extra):
    """Hydra CLI arguments of a job that trains ``seeds`` into ``run_root/seed<k>``."""
    args = get_overrides(
        *extra,
        f"trainer.seeds=[{','.join(str(int(s)) for s in seeds)}]",
        f"trainer.group={group}-{CFG.profile}",
        f"hydra.run.dir={run_root}",
    )
    return get_shell_args(args)


def seeds_root(path):
    """The cell directory above a ``.../seed<k>/<file>`` output."""
    return os.path.dirname(os.path.dirname(path))


def get_train_cell_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every Table I seed of one cell."""
    return get_seeds_overrides(CFG.trainer.seeds, seeds_root(output.metrics[0]), "workflow",
                               f"data={wildcards.data}", f"model={wildcards.model}")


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
        TRAIN_METRICS,
        data=DATASETS,
        model=list(CFG.report.models),
        seed=list(CFG.trainer.seeds),
    )


TASK_POOLS = {"I": "task1", "II": "task2"}


def policy_checkpoint(task, name):
    """The per-task pooled checkpoint of model policy ``name``, one path: trained on the
    snapshot datasets, on the planner's key points (docs/design.md#planner-key-points) or
    after the last DAgger round (docs/design.md#dagger); none for the others (a one-file
    list would reach the script as a list on a cluster's job step).

    See docs/design.md#planner-and-rollouts.
    """
    if name not in model_policies():
        return []
    entry, data, seed = policy(name), TASK_POOLS[task], CFG.trainer.seeds[0]
    if entry.source == "planner":
        paths = expand(rules.train_planner.output.checkpoint, data=data, model=entry.model,
                       seed=seed)
    elif entry.source == "dagger":
        paths = expand(rules.train_dagger.output.checkpoint, data=data, model=entry.model,
                       round=CFG.data.dagger_rounds, seed=seed)
    else:
        paths = expand(TRAIN_CHECKPOINT, data=data, model=entry.model, seed=seed)
    (path,) = paths
    return path


def get_policy_checkpoint(wildcards):
    """:func:`policy_checkpoint` of a rollout job's task and policy wildcards."""
    return policy_checkpoint(wildcards.task, wildcards.policy)


def get_rollout_files(kind):
    """Rollout shard outputs (``episodes`` or ``trajectories``) of every policy on both
    tasks."""
    return expand(
        getattr(rules.rollout.output, kind),
        task=list(TASK_POOLS),
        policy=list(CFG.eval.policies),
        shard=range(CFG.eval.shards),
    )


def get_fov_train_inputs(wildcards):
    """The three splits of one dataset built at the sweep radius."""
    return get_split_files([wildcards.dataset], wildcards.fov)


def get_fov_train_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every seed of one FOV-sweep point (MLflow
    runs of giwt-fov)."""
    return get_seeds_overrides(
        CFG.fov.seeds, seeds_root(output.metrics[0]), "fov",
        f"data={wildcards.dataset}",
        f"model={wildcards.model}",
        *get_tag_overrides(wildcards.fov),
        f"trainer.max_epochs={CFG.fov.max_epochs}",
        "trainer.experiment=fov",
    )


def is_table1_point(dataset, fov, model, seed):
    """Whether a FOV-sweep point trains what a Table I cell trains (the default radius, a
    Table I dataset, model and seed, the same epochs): its run is then Table I's, not a copy."""
    return (
        fov == get_fov_tag()
        and dataset in DATASETS
        and model in CFG.report.models
        and int(seed) in [int(s) for s in CFG.trainer.seeds]
        and int(CFG.fov.max_epochs) == int(CFG.trainer.max_epochs)
    )


def get_fov_metrics():
    """Metrics of every FOV-sweep point; those of the default radius that Table I trains
    alike are read from Table I's runs (is_table1_point)."""
    files = []
    for dataset, fov, model, seed in itertools.product(
        CFG.fov.datasets, [get_fov_tag(r) for r in CFG.fov.radii], CFG.fov.models, CFG.fov.seeds
    ):
        if is_table1_point(dataset, fov, model, seed):
            files.append(TRAIN_METRICS.format(data=dataset, model=model, seed=int(seed)))
        else:
            files.append(FOV_METRICS.format(dataset=dataset, fov=fov, model=model, seed=int(seed)))
    return files


def get_trajectory_files():
    """Shard-0 trajectory files of the policies drawn in the trajectories figure."""
    return expand(
        rules.rollout.output.trajectories,
        task=list(TASK_POOLS),
        policy=list(CFG.report.trajectory_policies),
        shard=0,
    )


def get_gallery_datasets():
    """One Task I dataset per map type A, B, C for the scene gallery."""
    by_type = {}
    for name, entry in CFG.data.catalog.items():
        if entry.task == "I":
            by_type.setdefault(entry.map_type, name)
    return [by_type[t] for t in sorted(by_type)]


def get_tsne_checkpoint():
    """The Table I GIWT checkpoint whose test split feeds the t-SNE figure (one path)."""
    (path,) = expand(
        TRAIN_CHECKPOINT,
        data=CFG.report.tsne_checkpoint_data,
        model="giwt",
        seed=CFG.trainer.seeds[0],
    )
    return path


def get_tsne_split():
    """The test split of the t-SNE dataset (one path)."""
    (path,) = expand(rules.dataset.output.test, dataset=CFG.report.tsne_checkpoint_data,
                     fov=get_fov_tag())
    return path


def get_tsne_features(wildcards):
    """The t-SNE features file of rule tsne_features (an input function, so that a rule file
    included before report.smk can read it)."""
    return rules.tsne_features.output.npz


def get_figure_sources():
    """The saved results each figure input name stands for (giwt.report.figure_registry)."""
    return {
        "fov_sweep": {"csv": rules.fov_sweep.output.csv},
        "tsne": {"features": rules.tsne_features.output.npz},
        "ft_hist": {"episodes": rules.rollout_tables.output.episodes},
        "trajectories": {
            "trajectories": get_trajectory_files(),
            "scenes": expand(rules.eval_scenes.output.scenes, task=list(TASK_POOLS)),
        },
        "mode_trace": {
            "trajectories": expand(rules.rollout.output.trajectories, task="I",
                                   policy=CFG.report.trajectory_policies[-1], shard=0),
        },
        "scene_gallery": {
            "scenes": expand(rules.scenes.output.scenes, dataset=get_gallery_datasets()),
        },
        "model_input": {"split": get_model_input_split()},
    }


def get_figure_caption(wildcards):
    """The caption of one figure (its registry entry)."""
    return FIGURES[wildcards.figure].caption


def get_figure_inputs(wildcards):
    """The named inputs of one figure rule, checked against its registry entry."""
    sources = get_figure_sources()[wildcards.figure]
    wanted = FIGURES[wildcards.figure].inputs
    if set(sources) != set(wanted):
        raise WorkflowError(f"figure {wildcards.figure}: the workflow gives inputs "
                            f"{sorted(sources)}, the registry wants {sorted(wanted)}")
    return sources


def get_model_input_split():
    """The test split drawn in the model-input figure (report.model_input_data)."""
    (split,) = expand(rules.dataset.output.test, dataset=CFG.report.model_input_data,
                      fov=get_fov_tag())
    return split


def get_arena_checkpoint(wildcards):
    """The pooled checkpoint of an arena model policy: the pool of the arena's task (a
    traversal, giwt.sim.arena.TASK); none for the fixed policies."""
    from giwt.sim.arena import TASK as ARENA_TASK

    return policy_checkpoint(ARENA_TASK, wildcards.policy)


def get_arena_files():
    """The arena episode file of every policy of Table IV (arena.policies)."""
    return expand(rules.arena_rollout.output.episodes, policy=list(CFG.arena.policies))


def get_paper_tables():
    """Every LaTeX table of the paper, in order."""
    return [rules.table1.output.tex, rules.table1.output.paired_tex,
            rules.giwt_ablation.output.tex, rules.rollout_tables.output.table2,
            rules.rollout_tables.output.table3, rules.table4.output.tex]


def get_paper_figures():
    """The PDF of every registry figure, in the paper's order."""
    return expand(rules.figure.output.pdf, figure=list(FIGURES))


def get_figure_files():
    """Every file of every figure (all report.formats), in the paper's order."""
    return expand(rules.figure.output, figure=list(FIGURES))


def get_manifests():
    """The manifests of the six datasets (their sizes go into the captions)."""
    return expand(rules.dataset.output.manifest, dataset=DATASETS, fov=get_fov_tag())


def has_latexmk():
    """Whether the paper PDF can be compiled here."""
    return latexmk_path() is not None


def get_latexmk(wildcards):
    """Refuse the PDF before any job runs when latexmk is missing (the rule's only
    extra input is the latexmk binary itself)."""
    path = latexmk_path()
    if path is None:
        raise WorkflowError(
            "the results documents' PDFs (results/paper/*.pdf) need latexmk, which is not installed: "
            "apt-get install latexmk texlive-latex-recommended (or build main.tex only)"
        )
    return path


def get_final_output():
    """Everything `snakemake all` builds."""
    targets = (
        get_dataset_files()
        + rules.table1.output
        + rules.giwt_ablation.output
        + rules.giwt_choice.output
        + rules.rollout_tables.output
        + rules.fov_sweep.output
        + rules.table4.output
        + get_figure_files()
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


# ---- planner key points and DAgger (workflow/rules/planner.smk; docs/design.md#dagger) ----
wildcard_constraints:
    round=r"[1-9][0-9]*",
    cell=r"[a-z]+-[a-z]+-(pos|nopos)",


def get_planner_overrides(wildcards):
    """Overrides of a planner-key-point data job (docs/design.md#planner-key-points)."""
    return get_fov_overrides(wildcards) + ["data.keypoints=planner"]


def get_planner_shards(wildcards):
    """All planner-key-point shard files of one dataset at one perception radius."""
    return expand(rules.planner_shard.output.shard, dataset=wildcards.dataset,
                  fov=wildcards.fov, shard=range(CFG.data.shards))


def get_planner_split_files(datasets, fov_dir):
    """The train/test/val files and manifests of the given planner-key-point datasets."""
    out = rules.planner_dataset.output
    return expand([out.train, out.test, out.val, out.manifest], dataset=datasets, fov=fov_dir)


def get_planner_train_inputs(wildcards):
    """The planner-key-point splits of every dataset pooled by the ``data`` wildcard."""
    return get_planner_split_files(get_pool(wildcards.data), get_fov_tag())


def get_planner_train_overrides(wildcards, output):
    """Hydra CLI arguments of a training run on planner-key-point data."""
    return f"{get_train_overrides(wildcards, output)} data.keypoints=planner"


def get_dagger_checkpoint(wildcards):
    """The policy DAgger round k rolls out: trained on planner data (k = 1) or on round k-1."""
    seed, k = CFG.trainer.seeds[0], int(wildcards.round)
    if k == 1:
        (path,) = expand(rules.train_planner.output.checkpoint, data=wildcards.data,
                         model=wildcards.model, seed=seed)
    else:
        (path,) = expand(rules.train_dagger.output.checkpoint, data=wildcards.data,
                         model=wildcards.model, round=k - 1, seed=seed)
    return path


def get_dagger_previous_dir(wildcards):
    """Root of the data round k aggregates onto: the planner datasets, or round k-1."""
    k = int(wildcards.round)
    if k == 1:
        return os.path.dirname(os.path.dirname(os.path.dirname(
            rules.planner_dataset.output.manifest)))
    (root,) = expand(rules.dagger_round.output.root, data=wildcards.data,
                     model=wildcards.model, round=k - 1)
    return root


def get_dagger_previous(wildcards):
    """Input files of that data: the pool's planner splits and manifests, or round k-1."""
    if int(wildcards.round) == 1:
        return get_planner_split_files(get_pool(wildcards.data), get_fov_tag())
    return get_dagger_previous_dir(wildcards)


def get_dagger_scenes(wildcards):
    """The scene directories of the pool's datasets, in pool order."""
    return expand(rules.scenes.output.scenes, dataset=get_pool(wildcards.data))


def get_dagger_overrides(wildcards):
    """Overrides of one DAgger round: the policy's model."""
    return get_overrides(f"model={wildcards.model}", "data.keypoints=planner")


def get_dagger_train_overrides(wildcards, input, output):
    """Hydra CLI arguments of the training run on DAgger round k's aggregated data."""
    extra = get_shell_args(["data.keypoints=planner", f"data.dagger_dir={input.root}"])
    return f"{get_train_overrides(wildcards, output)} {extra}"


def get_dagger_targets():
    """The checkpoints of every planner-key-point and DAgger policy that eval.policies rolls
    out, on both task pools (a DAgger policy starts from its model's planner checkpoint)."""
    out = []
    for name in CFG.eval.policies:
        if name in model_policies() and policy(name).source != "snapshot":
            out += get_policy_checkpoint_all_tasks(name)
    return out


def get_policy_checkpoint_all_tasks(name):
    """The checkpoint of one model policy on each task pool."""
    return [policy_checkpoint(task, name) for task in TASK_POOLS]


# ---- the GIWT ablation and its val-chosen variant (workflow/rules/ablation.smk) ----
from giwt.report.ablation import ablation_cells, cell_overrides

#: The model trained with the ablation's choice, and where that choice is written (its
#: model config's variant_file, so that the path is kept in one place).
BEST_MODEL = "giwt_best"
BEST_VARIANT_FILE = os.path.relpath(model_conf_value(CFG, BEST_MODEL, "variant_file"))


def get_ablation_train_inputs(wildcards):
    """The three splits of the ablation's dataset."""
    return get_split_files([wildcards.data], get_fov_tag())


def get_ablation_train_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every seed of one ablation cell: GIWT with
    that cell's options."""
    return get_seeds_overrides(CFG.report.ablation.seeds, seeds_root(output.metrics[0]),
                               "ablation", f"data={wildcards.data}",
                               *cell_overrides(CFG, wildcards.cell))


def get_ablation_metrics():
    """Metrics of every ablation cell and seed (report.ablation)."""
    return expand(ABLATION_METRICS, data=CFG.report.ablation.data,
                  cell=list(ablation_cells(CFG)), seed=list(CFG.report.ablation.seeds))


def get_variant_choice(wildcards):
    """The ablation's choice file for a job that trains giwt_best; none for other models."""
    return [BEST_VARIANT_FILE] if wildcards.model == BEST_MODEL else []


# ---- Table II offline accuracy (workflow/rules/eval.smk, rule rollout_tables) ----
def get_offline_metrics():
    """The training metrics.json beside the checkpoint that each model policy rolls out,
    keyed ``task:policy`` (e.g. ``I:cnn``), for Table II's offline accuracy."""
    name = os.path.basename(TRAIN_METRICS)
    out = {}
    for task in TASK_POOLS:
        for rolled in CFG.eval.policies:
            # (not named `checkpoint`: at a line's start Snakemake reads that as a keyword)
            weights = policy_checkpoint(task, rolled)
            if weights:
                out[f"{task}:{rolled}"] = os.path.join(os.path.dirname(weights), name)
    return out


def get_offline_metric_files(wildcards):
    """The metrics files of :func:`get_offline_metrics`, in key order (an input function:
    the planner and DAgger rules are defined after the rollout rules)."""
    return list(get_offline_metrics().values())


def get_offline_metric_keys(wildcards):
    """The ``task:policy`` keys of :func:`get_offline_metrics`, in the files' order."""
    return list(get_offline_metrics())


# ---- the plumbing check (workflow/rules/fusion_plumbing.smk; docs/design.md#plumbing-check) ----
#: One run of the plumbing check: its own tree, apart from Table I's runs.
PLUMBING_METRICS = f"{RUNS}/plumbing/{{data}}/{{model}}/seed{{seed}}/metrics.json"
PLUMBING_CHECKPOINT = f"{RUNS}/plumbing/{{data}}/{{model}}/seed{{seed}}/checkpoint.pt"


def get_plumbing_splits(wildcards):
    """The augmented train/test/val splits of the ``data`` wildcard's dataset."""
    out = rules.plumbing_data.output
    return expand([out.train, out.test, out.val], dataset=wildcards.data, fov=get_fov_tag())


def plumbing_data_dir(split_file):
    """The ``paths.data_dir`` under which a training run finds an augmented split file
    (``<root>/datasets/<dataset>/<tag>/<split>.npz``, giwt.data.dataset.dataset_dir)."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(split_file))))


def get_plumbing_train_overrides(wildcards, input, output):
    """Hydra CLI arguments of the job that trains every seed of trainer.seeds on the
    augmented splits (its data directory read from its inputs; MLflow runs of
    giwt-plumbing)."""
    return get_seeds_overrides(
        CFG.trainer.seeds, seeds_root(output.metrics[0]), "plumbing",
        f"data={wildcards.data}",
        f"model={wildcards.model}",
        f"paths.data_dir={plumbing_data_dir(input.splits[0])}",
        f"trainer.max_epochs={CFG.fusion.plumbing.max_epochs}",
        "trainer.experiment=plumbing",
    )


def get_plumbing_test():
    """The augmented test split of fusion.plumbing.dataset (one path)."""
    (path,) = expand(rules.plumbing_data.output.test, dataset=CFG.fusion.plumbing.dataset,
                     fov=get_fov_tag())
    return path


def get_plumbing_runs(pattern):
    """``pattern`` (a run's metrics file) for every model and seed of the plumbing check."""
    p = CFG.fusion.plumbing
    return expand(pattern, data=p.dataset, model=list(p.models), seed=list(CFG.trainer.seeds))


# ---- the split protocol (workflow/rules/fusion_split.smk; docs/design.md#splits-by-map) ----
#: The data directory of the datasets split by sample (the paths.data_dir of their jobs; the
#: layout below it is the default one) and the runs trained on them.
SPLIT_SAMPLE_DATA = f"{DATA}/split_sample"
SPLIT_SAMPLE_METRICS = f"{RUNS}/split_sample/{{data}}/{{model}}/seed{{seed}}/metrics.json"
SPLIT_SAMPLE_CHECKPOINT = f"{RUNS}/split_sample/{{data}}/{{model}}/seed{{seed}}/checkpoint.pt"


def split_sample_path(path):
    """A file of the default data directory at its place in the by-sample one."""
    return os.path.join(SPLIT_SAMPLE_DATA, os.path.relpath(path, DATA))


def get_split_sample_overrides(wildcards):
    """Overrides of the merge of one dataset's default expert shards, split by sample."""
    return get_fov_overrides(wildcards) + ["data.split_by=sample"]


def get_split_sample_train_inputs(wildcards):
    """The three by-sample splits of the dataset of the ``data`` wildcard."""
    out = rules.dataset_by_sample.output
    return expand([out.train, out.test, out.val], dataset=wildcards.data, fov=get_fov_tag())


def get_split_sample_train_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every Table I seed of one cell on its
    dataset split by sample (its data directory; MLflow runs in the ``split`` experiment)."""
    return get_seeds_overrides(CFG.trainer.seeds, seeds_root(output.metrics[0]), "split_sample",
                               f"data={wildcards.data}", f"model={wildcards.model}",
                               "data.split_by=sample", f"paths.data_dir={SPLIT_SAMPLE_DATA}",
                               "trainer.experiment=split")


def get_split_protocol_metrics(split_by):
    """Metrics of every split-protocol cell and seed: the Table I runs (``map``) or the
    runs on the datasets split by sample (``sample``)."""
    pattern = TRAIN_METRICS if split_by == "map" else SPLIT_SAMPLE_METRICS
    sp = CFG.fusion.split_protocol
    return expand(pattern, data=list(sp.datasets), model=list(sp.models),
                  seed=list(CFG.trainer.seeds))


def get_split_protocol_stores(split_by, split):
    """The ``split`` (train or test) store of every split-protocol dataset, by map or by
    sample, in ``fusion.split_protocol.datasets`` order."""
    out = rules.dataset.output if split_by == "map" else rules.dataset_by_sample.output
    return expand(getattr(out, split), dataset=list(CFG.fusion.split_protocol.datasets),
                  fov=get_fov_tag())


def get_fusion_files(suffix, outputs):
    """The files ending in ``suffix`` (``.csv``, ``.tex``) among the fusion parts' outputs,
    in part order."""
    return [str(f) for out in outputs for f in out if str(f).endswith(suffix)]


def get_fusion_paper_outputs():
    """The fusion study's results document: its LaTeX, and its PDF where latexmk is here."""
    return rules.fusion_paper_tex.output + (rules.fusion_paper.output if has_latexmk() else [])


# ---- the communication radius (workflow/rules/fusion_rcom.smk; conf/fusion `rcom`) ----
RCOM = CFG.fusion.rcom
RCOM_METRICS = f"{RUNS}/rcom/{{data}}/{{fov}}/{{model}}/seed{{seed}}/metrics.json"
RCOM_CHECKPOINT = f"{RUNS}/rcom/{{data}}/{{fov}}/{{model}}/seed{{seed}}/checkpoint.pt"


def get_rcom_tags():
    """The data tag of each radius of fusion.rcom.radii (``r2.5``, ``r2.5c5.0``), in order."""
    return [data_tag(CFG.sensor.r_fov, r) for r in RCOM.radii]


def get_rcom_cells():
    """(pool, tag, model) of every training job of the sweep: the compared models at every
    radius, the baseline at the default one (get_fov_tag())."""
    from giwt.config.base import FUSION_BASELINE as BASELINE

    cells = [(p, get_fov_tag(), BASELINE) for p in RCOM.pools]
    for pool in RCOM.pools:
        for tag in get_rcom_tags():
            cells += [(pool, tag, m) for m in RCOM.models if m != BASELINE]
    return cells


def get_rcom_metrics():
    """The metrics.json of every run of the sweep, cell by cell and seed by seed."""
    return [path for pool, tag, model in get_rcom_cells()
            for path in expand(RCOM_METRICS, data=pool, fov=tag, model=model,
                               seed=list(CFG.trainer.seeds))]


def get_rcom_split_keys():
    """[pool, r_com, dataset] of every test split the figure reads, pool members in pool
    order: at each radius of the sweep and at the default one (the baseline's)."""
    radii = [float(r) for r in RCOM.radii]
    radii += [] if float(CFG.comm.r_com) in radii else [float(CFG.comm.r_com)]
    return [[pool, r, name] for pool in RCOM.pools for r in radii for name in get_pool(pool)]


def get_rcom_split_files(pattern):
    """``pattern`` (a dataset and data-tag output) at each of :func:`get_rcom_split_keys`."""
    return [expand(pattern, dataset=name, fov=data_tag(CFG.sensor.r_fov, r))[0]
            for _, r, name in get_rcom_split_keys()]


def get_rcom_train_inputs(wildcards):
    """The three splits of every member of the pool at the job's data tag."""
    return get_split_files(get_pool(wildcards.data), wildcards.fov)


def get_rcom_train_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every seed of one sweep cell."""
    return get_seeds_overrides(
        CFG.trainer.seeds, seeds_root(output.metrics[0]), "rcom",
        f"data={wildcards.data}",
        f"model={wildcards.model}",
        *get_tag_overrides(wildcards.fov),
        f"trainer.max_epochs={RCOM.max_epochs}",
    )


# ---- the fusion baselines (workflow/rules/fusion_baselines.smk; conf/fusion `baselines`) ----
BASELINES = CFG.fusion.baselines
#: Their datasets, in Table I's order (null in the config: all of Table I's).
BASELINE_DATASETS = [d for d in DATASETS if BASELINES.datasets is None or d in BASELINES.datasets]


def get_baseline_runs(with_cnn: bool = True):
    """The wildcards of the baselines' training runs on their datasets (Table I's run tree,
    so the `train` rule makes them), with those of Table I's CNN that they are paired with."""
    from giwt.config.base import FUSION_BASELINE

    models = [FUSION_BASELINE] * with_cnn + list(BASELINES.models)
    return dict(data=BASELINE_DATASETS, model=models, seed=list(CFG.trainer.seeds))


# ---- the cylinder size (workflow/rules/fusion_cylinders.smk; conf/fusion `cylinders`) ----
#: The paper's literal reading, its data directory (the default layout below it) and runs.
RADIUS = "world.cylinder_size=radius"
RADIUS_DATA = f"{DATA}/cylinder_radius"
RADIUS_METRICS = f"{RUNS}/cylinder_radius/{{data}}/{{model}}/seed{{seed}}/metrics.json"
RADIUS_CHECKPOINT = f"{RUNS}/cylinder_radius/{{data}}/{{model}}/seed{{seed}}/checkpoint.pt"


def get_radius_overrides(wildcards):
    """A data job's overrides (its data tag's radii) with the cylinders drawn by radius."""
    return get_fov_overrides(wildcards) + [RADIUS]


def get_radius_runs(pattern):
    """``pattern`` for every dataset, model and seed of fusion.cylinders."""
    c = CFG.fusion.cylinders
    return expand(pattern, data=list(c.datasets), model=list(c.models), seed=list(CFG.trainer.seeds))


def get_radius_train_overrides(wildcards, output):
    """Hydra CLI arguments of the job that trains every seed of one model on the radius
    data (in RADIUS_DATA; MLflow runs of giwt-cylinders)."""
    return get_seeds_overrides(
        CFG.trainer.seeds, seeds_root(output.metrics[0]), "cylinder-radius",
        f"data={wildcards.data}",
        f"model={wildcards.model}",
        f"paths.data_dir={RADIUS_DATA}",
        RADIUS,
        "trainer.experiment=cylinders",
    )


# ---- the leave rule (workflow/rules/fusion_leave.smk; conf/fusion `leave_rule`) ----
LEAVE_PAPER = "planner.leave_rule=paper"


def get_leave_rollouts(outputs):
    """The episodes files of a rollout rule's ``outputs`` (rollout or leave_rollout) for
    the compared policies."""
    return expand(
        outputs.episodes,
        task=list(TASK_POOLS),
        policy=list(CFG.fusion.leave_rule.policies),
        shard=range(CFG.eval.shards),
    )
