# MLflow tracking in the local SQLite store (SPEC 7, 10).
enabled: true
tracking_uri: ${paths.mlflow_uri}
experiments:               # one experiment per stage
  data: giwt-data
  train: giwt-train
  eval: giwt-eval
  fov: giwt-fov
