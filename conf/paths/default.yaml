# Every directory the pipeline uses. root_dir is the working directory (the
# repository root when run as documented), or $GIWT_ROOT when set (tests point it at
# tmp_path).
root_dir: ${oc.env:GIWT_ROOT,${giwt_cwd:}}
data_dir: ${paths.root_dir}/data
results_dir: ${paths.root_dir}/results
log_dir: ${paths.root_dir}/logs
output_dir: ${paths.results_dir}/runs
mlflow_dir: ${paths.results_dir}/mlflow
mlflow_uri: sqlite:///${paths.mlflow_dir}/mlflow.db
