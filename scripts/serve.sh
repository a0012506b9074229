#!/usr/bin/env bash
# Sets up (installs what is missing) and serves the BiSELD web app on http://127.0.0.1:8080
# (localhost counts as a secure origin: the microphone and WebGPU work there).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-tools.sh core
bash scripts/install-tools.sh web
exec trunk serve --release --no-autoreload --address 127.0.0.1 --port "${PORT:-8080}"
