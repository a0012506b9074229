#!/usr/bin/env bash
# Runs every test of BiSELD web: Rust unit + integration tests, the wasm build checks, the
# wasm tests (Chromium via chromedriver, and Node.js), and the browser end-to-end tests in
# headless Chromium.
# Installs what is missing first (scripts/install-tools.sh). Prints the time of each phase.
set -euo pipefail
cd "$(dirname "$0")/.."
T0=$(date +%s)
phase() { printf '\n=== [%s, +%ss] %s\n' "$(date +%T)" "$(( $(date +%s) - T0 ))" "$*"; }

phase "install missing tools"
bash scripts/install-tools.sh all

phase "rustfmt"
cargo fmt --all --check

phase "clippy (the lints the workspace declares; warnings are errors), native and wasm32"
cargo clippy --workspace --all-targets --features biseld-tests/model -- -D warnings
cargo clippy -p biseld-web -p biseld-web-gpu --target wasm32-unknown-unknown --all-targets -- -D warnings

phase "native tests (cargo test --workspace)"
# Every feature but `tch` (it links libtorch: the LibTorch phase below).
cargo test --workspace --features biseld-tests/model --no-fail-fast 2>&1 | tee /tmp/biseld-native-tests.log
grep -q "test result:" /tmp/biseld-native-tests.log

phase "core library builds for wasm32 (no I/O, no CLI; with and without the model)"
cargo check -p biseld --no-default-features --target wasm32-unknown-unknown
cargo check -p biseld --no-default-features --features model --target wasm32-unknown-unknown

phase "wasm tests (native equals wasm): the golden BTFF and the shipped model on flex and on WebGPU (SwiftShader) in headless Chromium via chromedriver, the unit tests under Node.js"
export CHROMEDRIVER="${CHROMEDRIVER:-$(command -v chromedriver)}" WASM_BINDGEN_TEST_TIMEOUT="${WASM_BINDGEN_TEST_TIMEOUT:-600}"
cargo test -p biseld-web --target wasm32-unknown-unknown
cargo test -p biseld-web-gpu --target wasm32-unknown-unknown

phase "browser app build (trunk; dev profile, whose dependencies are optimized and shared with the wasm tests)"
trunk build

phase "browser end-to-end tests (headless Chromium; the operator view's memory soak runs ${BISELD_SOAK_S:-120} s)"
# The operator view's memory soak: 2 minutes here (and in CI); the 10-minute live session of
# issues 6 and 8 runs before a release with BISELD_SOAK_S=600 (docs/RELIABILITY.md).
(cd tests/browser && BISELD_SOAK_S="${BISELD_SOAK_S:-120}" node --test --test-reporter=spec)

phase "all tests passed"
