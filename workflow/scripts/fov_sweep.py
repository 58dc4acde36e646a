"""Snakemake: collect the FOV-sweep points (r_fov, model, dataset, seed, test_acc) as CSV."""

from giwt.config import script_config
from giwt.report.tables import fov_sweep_frame
from giwt.utils import write_text

cfg = script_config(snakemake)  # noqa: F821
frame = fov_sweep_frame(snakemake.input.metrics)  # noqa: F821
write_text(snakemake.output.csv, frame.to_csv(index=False))  # noqa: F821
