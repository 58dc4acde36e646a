# Tables and figures (docs/design.md#experiments-and-outputs).
formats: [pdf, png]
tsne_samples: 400
tsne_perplexity: 30
models: [cnn, sage, gat, giwt, giwt_best]   # rows of Table I, in order (giwt_best: the ablation's val choice)
trajectory_policies: [right, giwt]   # the two policies drawn in the trajectories figure
tsne_checkpoint_data: ds1            # Table I run whose GIWT checkpoint and test split feed t-SNE
bootstrap: 1000                      # Table II: bootstrap resamples of the 95 % intervals
table3_maps: 10                      # Table III: first Task II evaluation maps listed
table3_policies: [left, right, random, cnn, giwt]   # Table III columns, in order
model_input_data: ds4                 # test split of the model-input figure (Fig. 3b): Task II, wide graphs
ablation:                             # the GIWT ablation: its table and the variant
  data: ds4                           #   giwt_best trains, chosen on validation accuracy only
  seeds: [0]
  grid: null                          # null: the full grid of +experiment=giwt_ablation
paper_table1:                         # the paper's Table I (test accuracy by dataset), for the verdicts
  cnn: {ds1: 0.755, ds2: 0.764, ds3: 0.768, ds4: 0.772, ds5: 0.771, ds6: 0.776}
  sage: {ds1: 0.785, ds2: 0.800, ds3: 0.795, ds4: 0.801, ds5: 0.808, ds6: 0.809}
  gat: {ds1: 0.787, ds2: 0.792, ds3: 0.797, ds4: 0.810, ds5: 0.816, ds6: 0.814}
  giwt: {ds1: 0.809, ds2: 0.817, ds3: 0.816, ds4: 0.821, ds5: 0.820, ds6: 0.817}
