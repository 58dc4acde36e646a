# MLflow tracking in the local SQLite store (docs/design.md#experiments-and-outputs, #tool-pitfalls).
enabled: true
# false: each run is logged to the store as it happens. true (set by the workflow for its
# jobs): a job records its run as JSON under paths.mlflow_dir/pending and the Snakemake
# process logs every record when the workflow ends, so MLflow is imported once per
# invocation instead of once a job (giwt.run_records)
defer: false
tracking_uri: ${paths.mlflow_uri}
experiments:               # one experiment per stage
  data: giwt-data
  train: giwt-train
  eval: giwt-eval
  fov: giwt-fov
  plumbing: giwt-plumbing  # the plumbing check (docs/design.md#plumbing-check)
  split: giwt-split         # the runs on datasets split by sample (docs/design.md#splits-by-map)
  cylinders: giwt-cylinders  # the runs on cylinders drawn by radius (docs/design.md#cylinder-size)
# What `mlflow ui` shows (README "Comparing runs in MLflow"); giwt.tracking.init_store writes
# these as experiment tags.
ui:
  host: 127.0.0.1          # python -m giwt.tracking_ui serves the store here (local only)
  port: 5000
  # experiment tag mlflow.experimentKind: MLflow 3.18's name for model training (its JS bundle,
  # ExperimentKind.CUSTOM_MODEL_DEVELOPMENT); the other kind is genai_development
  experiment_kind: custom_model_development
  # config keys that make a variant (model.* ones only where the network takes them; keys
  # a config lacks are skipped): runs equal in dataset, model, these values and r_fov, and
  # different only in seed, share one `cell` tag (one Table I cell)
  variant_keys: [model.self_term, model.beta, model.pos_embedding, data.keypoints,
                 data.dagger_rounds]
  # a saved runs-table view per stage (listed under "Views", opened by ?viewStateShareKey=<key>):
  # runs grouped by these tags with the mean of each metric, these tag and metric columns
  views:
    train:
      name: Table I cells (mean over seeds)
      group_by: [cell]
      tags: [dataset, model, variant, seed]
      metrics: [test_acc, best_val_acc]
      order_by: test_acc
    fov:
      name: FOV sweep cells (mean over seeds)
      group_by: [cell]
      tags: [dataset, model, variant, r_fov, seed]
      metrics: [test_acc, best_val_acc]
      order_by: test_acc
    split:
      name: Cells split by sample (mean over seeds)
      group_by: [cell]
      tags: [dataset, model, variant, seed]
      metrics: [test_acc, best_val_acc]
      order_by: test_acc
    plumbing:
      name: Plumbing check cells (mean over seeds)
      group_by: [cell]
      tags: [dataset, model, variant, seed]
      metrics: [test_acc, best_val_acc]
      order_by: test_acc
