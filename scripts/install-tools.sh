#!/usr/bin/env bash
# Installs what building, serving and testing BiSELD web needs, only where it is missing.
# Idempotent; safe to run as root on a fresh Debian machine (no standard input needed).
# Usage: scripts/install-tools.sh [core|web|browser|python|all]   (default: all)
set -euo pipefail
what="${1:-all}"
export DEBIAN_FRONTEND=noninteractive
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
WASM_BINDGEN_VERSION=0.2.130   # must equal the wasm-bindgen pin in Cargo.toml
TRUNK_VERSION='^0.21'          # trunk 0.22 needs rustc >= 1.96.1 (docs/CONVENTIONS.md §13)

log() { printf '[install %s] %s\n' "$(date +%T)" "$*"; }
apt_updated=0
apt_need() { # apt_need PKG... : installs the packages that are not installed
  local missing=()
  for p in "$@"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p"); done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ $apt_updated -eq 0 ]; then log "apt-get update"; $SUDO apt-get update -qq; apt_updated=1; fi
  log "apt-get install ${missing[*]}"
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

core() {
  command -v cargo >/dev/null || { echo "cargo not found: install Rust with rustup (stable >= 1.95) first" >&2; exit 1; }
  for c in clippy rustfmt; do
    cargo "${c/rustfmt/fmt}" --version >/dev/null 2>&1 || { log "rustup component add $c"; rustup component add "$c"; }
  done
  # espeak-ng/flite: `biseld corpus build` makes its speech clips with them (and its kill test runs it);
  # dpkg-dev's dpkg-deb ships with every Debian, listed for minimal images. openssl makes the
  # test certificate of `biseld send`'s wss:// test (crate/tests/send.rs).
  apt_need libmysofa1 fonts-dejavu-core espeak-ng flite dpkg openssl
}
# Build tools are compiled from crates.io (no prebuilt binaries reach this machine). Without
# trunk's fat LTO and single codegen unit, and with both builds side by side, they took 0.77x
# the time (542 s, docs/BENCHMARKS.md "Setup and CI"); opt-level 1 cuts more. They are build
# tools, not what the page runs (wasm-bindgen's pass over a 40-MB module takes seconds).
# Each builds in its own temporary directory (no CARGO_TARGET_DIR): in a shared one, cargo's
# lock on it made the page's build beside them wait (scripts/serve.sh, scripts/test.sh).
quick_install() {
  CARGO_PROFILE_RELEASE_LTO=false CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16 CARGO_PROFILE_RELEASE_OPT_LEVEL=1 \
    env -u CARGO_TARGET_DIR -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS cargo install ${TOOLS_ROOT:+--root "$TOOLS_ROOT"} "$@"
}
web() {
  # python3 runs trunk's post-build hook (scripts/strip_wasm_names.py).
  command -v python3 >/dev/null || apt_need python3
  rustup target list --installed | grep -qx wasm32-unknown-unknown || { log "rustup target add wasm32-unknown-unknown"; rustup target add wasm32-unknown-unknown; }
  local pids=() names=()
  if ! wasm-bindgen --version 2>/dev/null | grep -q "$WASM_BINDGEN_VERSION"; then
    log "cargo install wasm-bindgen-cli $WASM_BINDGEN_VERSION (in the background)"
    # Not --locked: its lock file pins a webpki-roots release that crates.io no longer serves.
    quick_install wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION" & pids+=($!); names+=(wasm-bindgen-cli)
  fi
  if ! trunk --version 2>/dev/null | grep -q '^trunk 0\.21'; then
    log "cargo install trunk $TRUNK_VERSION (in the background)"
    quick_install --locked trunk --version "$TRUNK_VERSION" & pids+=($!); names+=(trunk)
  fi
  local i failed=0
  for i in "${!pids[@]}"; do
    if wait "${pids[$i]}"; then log "${names[$i]} installed"; else log "installing ${names[$i]} failed"; failed=1; fi
  done
  [ "$failed" -eq 0 ] || { echo "a build tool failed to install: see the cargo output above" >&2; exit 1; }
}
browser() {
  apt_need chromium chromium-driver
  command -v npm >/dev/null || apt_need nodejs npm
  if [ ! -x tests/browser/node_modules/.bin/playwright-core ] && [ -f tests/browser/package.json ]; then
    log "npm ci (playwright-core)"; (cd tests/browser && npm ci --no-audit --no-fund --silent)
  fi
}
# pyroomacoustics: the peer of the room renderer's test (tests/tests/room_peer.rs), pinned.
PYROOMACOUSTICS_VERSION=0.11.0
python() {
  python3 -c "import numpy, librosa, soundfile, pyroomacoustics as p; assert p.__version__ == '$PYROOMACOUSTICS_VERSION'" 2>/dev/null && return 0
  log "pip install numpy librosa soundfile pyroomacoustics==$PYROOMACOUSTICS_VERSION"
  python3 -m pip install -q --disable-pip-version-check numpy librosa soundfile "pyroomacoustics==$PYROOMACOUSTICS_VERSION"
}
case "$what" in
  core) core ;; web) web ;; browser) browser ;; python) python ;;
  all) core; web; browser; python ;;
  *) echo "unknown part '$what': use core, web, browser, python or all" >&2; exit 2 ;;
esac
log "done ($what)"
