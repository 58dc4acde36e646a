#!/usr/bin/env bash
# Serve an MLflow store on 127.0.0.1 and capture, in headless Chromium, what a researcher sees:
# one experiment opened as `mlflow ui` users open it (the plain link) and through the project's
# link (model-training runs view with the saved view). Writes <name>.png and <name>.html (the
# rendered DOM) for both into OUT_DIR.
#   scripts/mlflow_ui_check.sh results/mlflow/mlflow.db /tmp/screens 2 [project_url_suffix]
# The suffix defaults to giwt.tracking.runs_url's for the train stage; UI_CHECK_WINDOW=W,H and
# UI_CHECK_BUDGET_MS (virtual time the page gets) change the capture.
set -euo pipefail
DB=${1:?usage: mlflow_ui_check.sh STORE.db OUT_DIR [EXPERIMENT_ID] [SUFFIX]}
OUT=${2:?usage: mlflow_ui_check.sh STORE.db OUT_DIR [EXPERIMENT_ID] [SUFFIX]}
EXP=${3:-2}
SUFFIX=${4:-"runs?workflowType=machine_learning&viewStateShareKey=giwt-train"}
BUDGET=${UI_CHECK_BUDGET_MS:-15000}
SIZE=${UI_CHECK_WINDOW:-1600,1000}
command -v chromium >/dev/null || { echo "chromium not found (apt-get install chromium)" >&2; exit 3; }
[ -f "$DB" ] || { echo "$DB: no such MLflow store" >&2; exit 2; }
mkdir -p "$OUT"
PORT=$(python -c "import socket; s=socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])")
TMP=$(mktemp -d)
# its own process group, so that stopping it stops uvicorn too; no job runner (huey workers)
MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false setsid mlflow server --backend-store-uri "sqlite:///$(realpath "$DB")" --default-artifact-root "$TMP/art" \
    --host 127.0.0.1 --port "$PORT" --workers 1 >"$OUT/server.log" 2>&1 &
SERVER=$!
stop() {
    kill -- -"$SERVER" 2>/dev/null || true
    for _ in $(seq 20); do kill -0 -- -"$SERVER" 2>/dev/null || break; sleep 0.5; done
    kill -9 -- -"$SERVER" 2>/dev/null || true
    rm -rf "$TMP"
}
trap stop EXIT
for _ in $(seq 120); do
    curl -sf "http://127.0.0.1:$PORT/health" >/dev/null && break
    kill -0 "$SERVER" 2>/dev/null || { echo "mlflow server exited, see $OUT/server.log" >&2; exit 4; }
    sleep 1
done
curl -sf "http://127.0.0.1:$PORT/health" >/dev/null || { echo "mlflow server not up" >&2; exit 4; }
shot() {  # name url: a fresh browser profile each time (no remembered workflow type)
    local flags=(--headless --no-sandbox --disable-gpu --user-data-dir="$TMP/profile-$1"
                 --window-size="$SIZE" --virtual-time-budget="$BUDGET")
    timeout 120 chromium "${flags[@]}" --screenshot="$OUT/$1.png" "$2" >/dev/null 2>&1
    rm -rf "$TMP/profile-$1"
    timeout 120 chromium "${flags[@]}" --dump-dom "$2" >"$OUT/$1.html" 2>/dev/null
    echo "$OUT/$1.png $2"
}
shot plain "http://127.0.0.1:$PORT/#/experiments/$EXP"
shot project "http://127.0.0.1:$PORT/#/experiments/$EXP/$SUFFIX"
