#!/usr/bin/env bash
# Sets up (installs what is missing) and serves the BiSELD web app on http://127.0.0.1:8080
# (localhost counts as a secure origin: the microphone and WebGPU work there).
#
#   bash scripts/serve.sh             # the dev profile: the build scripts/test.sh makes and reuses
#                                     # (dependencies and the core library optimized, opt-level 3)
#   bash scripts/serve.sh --release   # the size-optimized release build (smaller download; a
#                                     # longer build: docs/BENCHMARKS.md)
set -euo pipefail
cd "$(dirname "$0")/.."
profile=()
case "${1:-}" in
  "") ;;
  --release) profile=(--release) ;;
  *) echo "usage: scripts/serve.sh [--release]" >&2; exit 2 ;;
esac
T0=$(date +%s)
echo "[serve] installing what is missing (first run on a new machine: wasm-bindgen-cli and trunk, about 17 min)"
bash scripts/install-tools.sh core
bash scripts/install-tools.sh web
echo "[serve] tools ready after $(( $(date +%s) - T0 )) s; building the page (${profile[*]:-dev profile}); cargo shows its progress"
exec trunk serve "${profile[@]}" --no-autoreload --address 127.0.0.1 --port "${PORT:-8080}"
