#!/usr/bin/env bash
# Scores trained models the way models/README.md reports them: splits test, test-offgrid,
# test-h, test-v, clean and with test-split backgrounds at 20 and 0 dB SNR (over the active
# frames), plus live (sliding-window) inference on test. One JSON per run in OUT, then a Markdown table.
#
#   scripts/eval_models.sh BIN DATA CORPUS OUT NAME=MODEL [NAME=MODEL ...]
#   e.g. scripts/eval_models.sh target/release/biseld data/binaural data/corpus models/eval \
#          trinity-lite=models/biseld.biseld crnn=/work/runs/ship-crnn/best.biseld
set -euo pipefail
BIN=$1 DATA=$2 CORPUS=$3 OUT=$4
shift 4
mkdir -p "$OUT"
for spec in "$@"; do
  name=${spec%%=*} model=${spec#*=}
  for split in test test-offgrid test-h test-v; do
    "$BIN" eval --model "$model" --data "$DATA" --split "$split" --json "$OUT/$name.$split.clean.json"
    for snr in 20 0; do
      "$BIN" eval --model "$model" --data "$DATA" --split "$split" --snr "$snr" \
        --noise-dir "$CORPUS/background/test" --json "$OUT/$name.$split.snr$snr.json"
    done
  done
  "$BIN" eval --model "$model" --data "$DATA" --split test --live 100,5 --json "$OUT/$name.test.live.json"
done
python3 "$(dirname "$0")/eval_table.py" "$OUT"
