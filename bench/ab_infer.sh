#!/usr/bin/env bash
# Paired A/B of two `biseld` binaries on `biseld infer` (whole process wall time), runs
# alternating A, B, A, B … so that drift in the machine's speed hits both alike.
#   bash bench/ab_infer.sh A_BIN B_BIN [CLIP.wav] [PAIRS]
# CLIP defaults to 300 s of the demo clips back to back (made with sox), PAIRS to 8; the
# model is the shipped one, 2 rayon threads. Prints each pair and the medians' ratio B/A.
set -euo pipefail
cd "$(dirname "$0")/.."
A=$1 B=$2 CLIP=${3:-} PAIRS=${4:-8}
if [ -z "$CLIP" ]; then
  CLIP=/tmp/biseld-ab-clip300.wav
  d=public/demo
  sox $d/demo_test_00000.wav $d/demo_test_h_00000.wav $d/demo_test_v_00000.wav \
      $d/demo_test_00000.wav $d/demo_test_h_00000.wav $d/demo_test_v_00000.wav \
      $d/demo_test_00000.wav $d/demo_test_h_00000.wav $d/demo_test_v_00000.wav \
      $d/demo_test_00000.wav $d/demo_test_h_00000.wav $d/demo_test_v_00000.wav \
      $d/demo_test_00000.wav $d/demo_test_h_00000.wav $d/demo_test_v_00000.wav "$CLIP"
fi
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); clip $CLIP ($(soxi -D "$CLIP") s)"
out=$(mktemp)
for i in $(seq 1 "$PAIRS"); do
  for ab in a b; do
    bin=$A; [ $ab = b ] && bin=$B
    s=$(date +%s.%N)
    RAYON_NUM_THREADS=2 "$bin" infer --model models/biseld.biseld "$CLIP" --out "$out.$ab.csv" 2>/dev/null
    e=$(date +%s.%N)
    echo "$ab $(echo "$e - $s" | bc)"
  done
done | tee "$out"
cmp -s "$out.a.csv" "$out.b.csv" && echo "predictions: identical" || echo "predictions: differ"
python3 - "$out" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
a, b = (statistics.median(float(v) for k, v in rows if k == ab) for ab in "ab")
wins = sum(float(rows[i + 1][1]) < float(rows[i][1]) for i in range(0, len(rows), 2))
print(f"median A {a:.3f} s, B {b:.3f} s, B/A {b / a:.3f}; B faster in {wins} of {len(rows) // 2} pairs")
PY
rm -f "$out" "$out".*.csv
