# Every directory the pipeline uses (STYLE 9). root_dir is the repository root, or the
# GIWT_ROOT environment variable when set (tests point it at tmp_path).
root_dir: ${oc.env:GIWT_ROOT,${oc.env:PWD,.}}
data_dir: ${paths.root_dir}/data
results_dir: ${paths.root_dir}/results
log_dir: ${paths.root_dir}/logs
output_dir: ${paths.results_dir}/runs
mlflow_dir: ${paths.results_dir}/mlflow
mlflow_uri: sqlite:///${paths.mlflow_dir}/mlflow.db
