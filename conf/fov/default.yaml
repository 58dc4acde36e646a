# FOV sweep (docs/design.md#experiments-and-outputs): accuracy against perception radius.
# For every radius the expert data are regenerated from the same scenes with sensor.r_fov =
# r (scans, local maps of 2 r / 0.05 + 1 cells, neighbours with r_com = r_fov, key points),
# then every model is trained on them. Each sweep point is an MLflow run in the giwt-fov
# experiment, except a point that Table I trains alike (the default radius, a Table I
# dataset, model and seed, max_epochs equal to trainer.max_epochs): it reads Table I's run.
radii: [1.0, 1.5, 2.0, 2.5, 3.0]
datasets: [ds4]
models: [cnn, sage, gat, giwt, giwt_best]
seeds: [0]
max_epochs: 10             # trainer.max_epochs of the sweep runs
