"""Snakemake: generate one dataset's scene set (docs/design.md#world), tracked as an MLflow run."""

from giwt.config import script_config
from giwt.data.generate import generate_scenes_tracked

cfg = script_config(snakemake)  # noqa: F821
generate_scenes_tracked(cfg, snakemake.wildcards.dataset, snakemake.output.scenes)  # noqa: F821
