# Config and helpers of the workflow (STYLE 3): the Hydra config is composed once at parse
# time; rules get their parameters as Hydra override strings, never as a second copy.
import os

from snakemake.utils import validate

from giwt.config import compose_cfg, fov_tag


validate(config, schema="../schemas/config.schema.yaml")


def get_base_overrides():
    """Hydra overrides every job receives: the profile and the user's extra overrides."""
    base = [f"profile={config['profile']}"] if "profile" in config else []
    return base + list(config.get("overrides", []))


CFG = compose_cfg(get_base_overrides())
DATA = os.path.relpath(CFG.paths.data_dir)
RESULTS = os.path.relpath(CFG.paths.results_dir)
LOGS = os.path.relpath(CFG.paths.log_dir)
MLFLOW_READY = f"{os.path.relpath(CFG.paths.mlflow_dir)}/.initialized"
DATASETS = list(CFG.data.catalog)


wildcard_constraints:
    dataset="ds[0-9]+",
    fov=r"r[0-9]+\.[0-9]",
    shard=r"[0-9]+",
    split="train|test|val",


def get_fov_tag(r_fov=None):
    """Directory tag of a perception radius, e.g. ``r2.5``."""
    return fov_tag(CFG.sensor.r_fov if r_fov is None else r_fov)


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


def get_dataset_files(fov=None):
    """The split files of all six datasets at a perception radius."""
    return expand(
        f"{DATA}/datasets/{{dataset}}/{{fov}}/{{split}}.npz",
        dataset=DATASETS,
        fov=get_fov_tag(fov),
        split=["train", "test", "val"],
    )


def get_final_output():
    """Everything `snakemake all` builds."""
    return get_dataset_files()
