#!/usr/bin/env bash
# BTFF speed, ours vs the Python peer, in one run on this machine (docs/BENCHMARKS.md).
# Also cross-checks the two implementations' outputs on the same clip.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-tools.sh python >/dev/null
tmp=$(mktemp -d)
python3 - "$tmp/noise60.wav" <<'PY'
import sys, numpy as np, soundfile as sf
rng = np.random.default_rng(1)
x = (rng.standard_normal((60 * 32000, 2)) * 0.1).astype(np.float32)
sf.write(sys.argv[1], x, 32000, subtype="FLOAT")
PY
echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== peer (single process; numpy/BLAS threads limited to 1)"
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 python3 bench/peer_btff.py "$tmp/noise60.wav" --bench 5 --out "$tmp/peer.npy"
echo "== ours (criterion, single-threaded)"
cargo bench -q -p biseld --bench btff -- --noplot 2>&1 | grep -E "^btff_60s|time:"
echo "== cross-check: ours vs peer on the same clip"
cargo run -q --release -p biseld -- features "$tmp/noise60.wav" --out "$tmp/ours.npy"
python3 bench/peer_btff.py "$tmp/noise60.wav" --compare "$tmp/ours.npy"
python3 bench/peer_btff.py tests/data/golden.wav --compare tests/data/golden_btff.npy
rm -rf "$tmp"
