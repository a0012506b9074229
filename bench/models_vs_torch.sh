#!/usr/bin/env bash
# Native inference and training-step time, ours (burn flex, and the compiled inference plan
# `Predictor` runs on the CPU) vs the same networks in PyTorch CPU and in onnxruntime (the
# PyTorch networks exported to ONNX), same thread count, in one run on this machine
# (docs/BENCHMARKS.md "Models"). Ends with the ratios ours / onnxruntime.
#
# Usage: bench/models_vs_torch.sh [MODELS]   (default trinity-lite,crnn,trinity-paper)
# Environment: BENCH_REPS (default 3), THREADS (default nproc), BENCH_VENV (the Python
# environment of the peers, default ~/.cache/biseld/bench-venv: made, and torch 2.9.0,
# onnxruntime 1.32.0 and onnx 1.23.2 installed into it, when missing — PyPI's torch wheel is
# a CUDA build, about 5 GB and 5 minutes the first time), BENCH_TRAIN_BATCH (16; 0 skips the
# training steps).
set -euo pipefail
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/cache/biseld-ci/target}   # the shared cargo cache (disk is limited)
cd "$(dirname "$0")/.."
MODELS="${1:-trinity-lite,crnn,trinity-paper}"
THREADS="${THREADS:-$(nproc)}"
VENV="${BENCH_VENV:-$HOME/.cache/biseld/bench-venv}"
export BENCH_REPS="${BENCH_REPS:-3}" RAYON_NUM_THREADS="$THREADS"
PY="$VENV/bin/python"
if ! "$PY" -c "import torch, onnxruntime, onnx" 2>/dev/null; then
  echo "== installing the peers into $VENV (torch 2.9.0, onnxruntime 1.32.0, onnx 1.23.2)"
  [ -x "$PY" ] || python3 -m venv "$VENV"
  "$PY" -m pip install -q torch==2.9.0 onnxruntime==1.32.0 onnx==1.23.2 numpy
fi
echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%F)"
echo "== ours: burn $(grep -A1 '^name = "burn"$' Cargo.lock | sed -n 2p | cut -d'"' -f2) flex, $THREADS rayon threads"
ours=$(cargo bench -q -p biseld --features model --bench model -- ${MODELS//,/ } 2>&1 | grep -E '^\|')
echo "$ours"
echo "== peer: PyTorch $("$PY" -c 'import torch; print(torch.__version__)') CPU"
OMP_NUM_THREADS="$THREADS" "$PY" bench/torch_models.py --threads "$THREADS" --reps "$BENCH_REPS" --models "$MODELS"
echo "== peer: onnxruntime CPU (the PyTorch networks exported to ONNX)"
onnx=$(OMP_NUM_THREADS="$THREADS" "$PY" bench/onnx_models.py --threads "$THREADS" --reps "$BENCH_REPS" --models "$MODELS" 2>/dev/null)
echo "$onnx"
echo "== ours / onnxruntime (60 s of audio; below 1 is faster than onnxruntime)"
echo "| model | batch 1 | batch 8 |"
echo "|---|---|---|"
for m in ${MODELS//,/ }; do
  o=$(echo "$ours" | awk -F'|' -v m="$m" '$2 ~ " "m" " {print $4, $5}')
  p=$(echo "$onnx" | awk -F'|' -v m="$m" '$2 ~ " "m" " {print $4, $5}')
  [ -n "$o" ] && [ -n "$p" ] || continue
  echo "$o $p" | awk -v m="$m" '{printf "| %s | %.2f× | %.2f× |\n", m, $1 / $3, $2 / $4}'
done
