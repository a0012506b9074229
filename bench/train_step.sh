#!/usr/bin/env bash
# Seconds per training step of a `biseld` binary inside `biseld train` itself (fresh data, its
# prefetch thread, the real optimizer), resumed on a copy of a run folder (docs/BENCHMARKS.md).
#
#   bench/train_step.sh NAME BIN RUN_DIR SECONDS [THREADS]
#
# e.g. bench/train_step.sh new target/release/biseld ~/biseld-runs/campaign 140 2
# The figure comes from the wall-clock timestamps of the trainer's "batch N" progress lines
# (the first one skipped: start-up), not from the trainer's own mean, which includes the
# earlier segments of a resumed epoch. Alternate binaries in one sitting and pause other
# work (kill -STOP) so that the figures compare. DATA (default data/) holds corpus/ and
# binaural/ as scripts/campaign.sh builds them.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$#" -ge 4 ] || { sed -n 2,11p "$0" >&2; exit 2; }
name=$1 bin=$2 src=$3 secs=$4 threads=${5:-2}
DATA="${DATA:-data}"
dir="${TMPDIR:-/tmp}/train-step-$name"
rm -rf "$dir"; cp -a "$src" "$dir"
( RAYON_NUM_THREADS=$threads "$bin" train --data "$DATA/binaural" --resume "$dir" --corpus "$DATA/corpus" \
    --hrtf public/hrtf/mit_kemar.hrir 2>&1 | while IFS= read -r l; do echo "$(date +%s.%N) $l"; done > "$dir.log" ) &
sleep "$secs"
# SIGKILL: no checkpoint is written into the copy (it is thrown away).
pkill -KILL -f -- "--resume $dir" || true
wait 2>/dev/null || true
python3 - "$dir.log" "$name" <<'PY'
import re, sys
pts = [(float(l.split()[0]), int(m.group(1))) for l in open(sys.argv[1]) if (m := re.search(r"batch (\d+)/", l))][1:]
if len(pts) < 2:
    sys.exit(f"{sys.argv[2]}: fewer than two progress lines after the first; run longer ({sys.argv[1]})")
(t0, b0), (t1, b1) = pts[0], pts[-1]
print(f"{sys.argv[2]}: {(t1 - t0) / (b1 - b0):.3f} s per step over steps {b0}-{b1}")
PY
rm -rf "$dir"
