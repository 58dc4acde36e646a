#!/usr/bin/env bash
# GPU check of the paper profile: trains one paper-size GIWT run (widths
# [16, 32, 64], trainer.cuda_batch_size, bf16 autocast, pinned non-blocking batches) for a
# few epochs on CUDA, prints its graphs/s and the projected wall time of every training job
# of the paper profile. Exits non-zero (2) without a GPU.
#   usage: scripts/gpu_check.sh [EPOCHS]     (run from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
EPOCHS="${1:-3}"
python - "$EPOCHS" <<'PY'
import json, sys
import torch
from giwt.config import ConfigError

if not torch.cuda.is_available():
    print("gpu_check: no CUDA device (trainer.device=cuda needs a GPU and a CUDA build of "
          f"torch; this torch is {torch.__version__})", file=sys.stderr)
    sys.exit(2)
from giwt.bench.train import gpu_check

try:
    out = gpu_check(epochs=int(sys.argv[1]))
except ConfigError as err:
    print(f"gpu_check: {err}", file=sys.stderr)
    sys.exit(2)
print(json.dumps(out))
PY
