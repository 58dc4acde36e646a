"""Snakemake: compile results/paper/main.tex with latexmk (required: the PDF was asked for)."""

from giwt.config import script_config
from giwt.report.paper import compile_paper

script_config(snakemake)  # noqa: F821
compile_paper(snakemake.input.tex, require=True, log_file=snakemake.log[0] + ".latexmk")  # noqa: F821
