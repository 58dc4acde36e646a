# GIWT, the variant chosen on the validation split only (docs/design.md#giwt-self-term):
# self_term, beta and pos_embedding come from variant_file, which the workflow's
# giwt_ablation rule writes from the ablation runs' validation accuracy
# (giwt.report.ablation). Table I, Table II and the FOV sweep show it beside "GIWT (as
# published)" (model=giwt).
#   python -m giwt.train model=giwt_best data=ds4   (after snakemake -j2 results/tables/giwt_best.json)
defaults:
  - giwt
  - _self_
name: giwt_best
variant_file: ${paths.results_dir}/tables/giwt_best.json
