#!/usr/bin/env bash
# Opt-in tests of the GPU backends (`--device wgpu|vulkan`, cargo features `wgpu` and `vulkan`):
# on this machine's GPU, or on Mesa's software Vulkan (lavapipe) where there is none.
#
#   bash scripts/test_gpu_backends.sh [--bench]
#
# 1. Installs Debian's mesa-vulkan-drivers (lavapipe) when no Vulkan driver is there (as root).
# 2. The library's and CLI's backend tests, built with `--features wgpu` (FEATURES=vulkan for
#    the SPIR-V path on a real GPU): model::train::tests::wgpu_trains_like_flex (one
#    checkpoint, one batch: the loss and every parameter's gradient equal flex's; then three
#    steps on each, and the weights brought back to flex predict the same), the CLI's device
#    test (it opens, names its adapter, computes), and the rest of the training tests.
# 3. The GPU job (scripts/gpu_train.sh) end to end on `--device wgpu`: corpus pack → unpack →
#    validation synthesis → `biseld train --fresh` to the wall time → model, curve, summary.
# 4. A GPU run that finds no adapter (Vulkan and EGL hidden) stops with an error that says so.
# 5. With --bench: the timing table (bench::table) on the GPU device and on flex, one build.
#
# Not part of scripts/test.sh (CI): the wgpu runtime adds about half an hour of compiling on
# two cores. CARGO_TARGET_DIR defaults to target-gpu so the default build's cache stays as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
BENCH=0
[ "${1:-}" = "--bench" ] && BENCH=1

icd() { ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json 2>/dev/null | head -1; }
if [ -z "$(icd)" ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "== no Vulkan driver: installing Mesa's lavapipe (mesa-vulkan-drivers)"
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q mesa-vulkan-drivers >/dev/null
    else
        echo "no Vulkan driver found; install one (Debian: sudo apt install mesa-vulkan-drivers)" >&2
        exit 1
    fi
fi
echo "== Vulkan drivers: $(ls /usr/share/vulkan/icd.d/ /etc/vulkan/icd.d/ 2>/dev/null | grep json | tr '\n' ' ')"

export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target-gpu}"
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
# `wgpu` (WGSL kernels) by default: Mesa 22.3's lavapipe (Debian 12) crashes compiling the SPIR-V
# kernels of `vulkan` (SIGSEGV in vkCreateComputePipelines). On a real GPU driver, FEATURES=vulkan.
FEATURES="${FEATURES:-wgpu}"
DEVICE=$([ "$FEATURES" = vulkan ] && echo vulkan || echo wgpu)
features=(-p biseld --features "$FEATURES")
# The optimizer state of a resumed run loads on burn's implicit device, the GPU in this build:
# keep that one flex, as the CLI does (crate/src/main.rs), so only the explicit devices are GPUs.
export BURN_DEVICE=flex
# lavapipe's window-system code wants a runtime folder (harmless warnings without one).
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"

echo "== backend and training tests (--features $FEATURES)"
cargo test "${features[@]}" --lib --bins -- --test-threads 1 --nocapture \
    trains_like_flex opens_names gradients_leave model::train::tests cli::device

echo "== the GPU job on --device $DEVICE"
BISELD_GPU_JOB_DEVICE=$DEVICE BISELD_GPU_JOB_MINUTES="${GPU_JOB_MINUTES:-2}" \
    cargo test "${features[@]}" --test corpus_pack -- --nocapture the_gpu_job

echo "== no adapter: a clear error"
bin="$CARGO_TARGET_DIR/debug/biseld"
cargo build "${features[@]}" --bin biseld
# Hide the Vulkan drivers and EGL too: wgpu's automatic API falls back to OpenGL (Mesa's
# llvmpipe through EGL) when it finds no Vulkan, and runs there.
err=$(VK_ICD_FILENAMES=/nonexistent.json VK_DRIVER_FILES=/nonexistent.json \
    __EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent.json "$bin" infer \
    public/demo/demo_test_00000.wav --model models/biseld.biseld --device "$DEVICE" --out "$CARGO_TARGET_DIR/no-driver.csv" \
    2>&1 >/dev/null || true)
echo "$err"
grep -q "no usable .* adapter" <<<"$err" || { echo "FAIL: no clear error without a driver" >&2; exit 1; }
if grep -q panicked <<<"$err"; then echo "FAIL: it panicked" >&2; exit 1; fi

if [ "$BENCH" = 1 ]; then
    for dev in "$DEVICE" flex; do
        echo "== timing table on $dev (dev profile: our crate and burn at opt-level 3, CubeCL at 1)"
        BENCH_DEVICE=$dev BENCH_MODELS="${BENCH_MODELS:-trinity-lite}" BENCH_REPS="${BENCH_REPS:-3}" \
            BENCH_TRAIN_BATCH="${BENCH_TRAIN_BATCH:-8}" \
            cargo test "${features[@]}" --lib bench_models -- --ignored --nocapture
    done
fi
echo "== GPU backend tests passed"
