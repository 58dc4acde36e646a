# The fusion study (`snakemake -j2 fusion`, docs/design.md#fusion-study): when does fusing the
# teammates' maps help? Its own target, not part of `all`. Every part reads the test splits
# only to score; nothing here is chosen on them.
oracle:
  # A* on the map known from scans, against the expert's label (docs/design.md#fusion-oracle)
  unknown: free            # cells no scan has seen: free (the planner's free-space assumption) | occupied
baselines:
  # fairer graph baselines and the simplest fusion (docs/design.md#fair-baselines), trained
  # as Table I's rows are (trainer.seeds, results/runs/train/<dataset>/<model>) and compared with
  # its CNN runs: results/tables/table1_fusion{,_paired}.{csv,tex}, and rows of the
  # neighbour ablation
  models: [cnn_fused, sage_pos, gat_pos]
  datasets: null           # null: every dataset of Table I (data.catalog)
cylinders:
  # the paper's literal cylinder size, the base radius (world.cylinder_size=radius): new
  # maps, expert data and training of these models (trainer.seeds) under
  # data/cylinder_radius, beside their Table I runs (docs/design.md#cylinder-size):
  # results/tables/cylinder_size.{csv,tex}
  datasets: [ds2, ds5]      # the cylinder maps (type B) of each task
  models: [cnn, giwt_best]  # cnn: the baseline of the paired differences
leave_rule:
  # Table II's fixed-turn rows under the paper's leave rule alone (planner.leave_rule=paper)
  # beside ours, on the same evaluation maps (docs/design.md#planner-and-rollouts):
  # results/tables/leave_rule.{csv,tex}
  policies: [left, right]   # each one of eval.policies, whose rollouts under ours it reuses
split_protocol:
  # the same datasets split by map (Table I) and by sample (data.split_by=sample)
  datasets: [ds1, ds4]
  models: [cnn, sage, giwt_best]   # cnn: the baseline of the paired differences
  # trained with trainer.seeds, the seeds of the Table I runs they are compared with
rcom:
  # the communication radius apart from the perception radius (sensor.r_fov stays as it is):
  # each pool's expert data rebuilt at comm.r_com = r for every radius r but the default
  # (tag r2.5c5.0), the models trained there with trainer.seeds, CNN once at the default
  # (its input is node 0's map alone); results/figures/fusion_vs_rcom.{pdf,png,csv}
  radii: [2.5, 3.75, 5.0]  # [m]
  pools: [task1, task2]
  models: [cnn, giwt_best, cnn_fused]  # cnn: the baseline of the gains
  # trainer.max_epochs of the sweep's runs, CNN's included. The sweep is the fusion study's
  # costliest part: at study's 10 epochs its 14 training jobs (3 seeds, encoder cost growing
  # with the neighbours and the fused canvas) take about 2 h of 2 cores; 4 (validation
  # accuracy peaks within 2-5 epochs) brings the sweep to about 70 min, quick's to about 9
  max_epochs: 4
plumbing:
  # a synthetic teammate whose map carries the label (docs/design.md#plumbing-check)
  dataset: ds4              # the dataset whose splits get the teammate
  mark: 11                  # side of the label's square of occupied cells [cells]
  models: [cnn, giwt_best]  # trained on the augmented splits with trainer.seeds; cnn: the contrast
  threshold: 0.95           # test accuracy a model that reads its neighbours' maps must reach
  max_epochs: ${trainer.max_epochs}
features:
  # what node 0's features separate and where GIWT looks (docs/design.md#features-and-attention):
  # results/tables/tsne_knn.{csv,tex} and results/figures/giwt_attention.{pdf,png,csv}
  knn: 5                    # neighbours of the leave-one-out vote (odd: two labels never tie)
