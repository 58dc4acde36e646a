"""Snakemake: the k-NN separability table of the t-SNE features (node 0's features at four
depths of the t-SNE checkpoint, leave-one-out in the full feature space).
"""

from giwt.config import script_config
from giwt.report import write_table
from giwt.report.tsne_knn import tsne_knn

cfg = script_config(snakemake)
frame, tex = tsne_knn(cfg, snakemake.input.features)
write_table(snakemake.output.tex, frame, tex)
