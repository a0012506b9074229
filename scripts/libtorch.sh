#!/usr/bin/env bash
# libtorch for `--device tch` (burn's LibTorch backend), offline-friendly: the CPU part of the
# torch 2.9.0 wheel on PyPI (the version tch 0.22 expects), no Python torch install needed.
#
#   eval "$(bash scripts/libtorch.sh)"   # fetch once (≈ 0.9 GB download, 0.5 GB kept), then
#                                        # export LIBTORCH and LD_LIBRARY_PATH
#   cargo build --release -p biseld --features tch
#
# PyPI's torch wheels are CUDA builds. What a CPU run needs of one: libtorch_cpu.so, libc10.so,
# libgomp and the headers; libtorch_cpu.so also names libcudart and libcupti (two small NVIDIA
# wheels, the versions torch 2.9.0 pins), which load without a GPU. libtorch.so itself only
# forwards to libtorch_cuda.so (≈ 1 GB with cuBLAS/cuDNN behind it), and tch links it without
# using a symbol of it, so an empty stand-in takes its place. For `--device tch-cuda` use a
# full CUDA libtorch instead (LIBTORCH=... of a pip-installed torch, docs/MODEL.md).
#
# Environment: LIBTORCH_HOME (default $HOME/.cache/biseld/libtorch-2.9.0-cpu).
set -euo pipefail
DEST="${LIBTORCH_HOME:-$HOME/.cache/biseld/libtorch-2.9.0-cpu}"
log() { printf '[libtorch] %s\n' "$*" >&2; }

if [ ! -f "$DEST/lib/libtorch_cpu.so" ] || [ ! -f "$DEST/lib/libtorch.so" ] || [ ! -d "$DEST/include/torch" ]; then
  command -v pip >/dev/null || { echo "scripts/libtorch.sh needs pip (python3-pip) to fetch the wheels" >&2; exit 1; }
  command -v cc >/dev/null || { echo "scripts/libtorch.sh needs a C compiler (build-essential)" >&2; exit 1; }
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' EXIT
  log "pip download torch==2.9.0 and its two CUDA runtime stubs (no dependencies) into $tmp"
  pip download --quiet --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
    --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
    --python-version 3.11 -d "$tmp" torch==2.9.0 \
    nvidia-cuda-runtime-cu12==12.8.90 nvidia-cuda-cupti-cu12==12.8.90 >&2
  mkdir -p "$tmp/x"
  for w in "$tmp"/*.whl; do
    unzip -q -o "$w" 'torch/lib/libtorch_cpu.so' 'torch/lib/libc10.so' 'torch/lib/libgomp.so.1' \
      'torch/include/*' 'nvidia/*/lib/libcudart.so.12' 'nvidia/*/lib/libcupti.so.12' -d "$tmp/x" 2>/dev/null || true
  done
  rm -rf "$DEST.partial"
  mkdir -p "$DEST.partial/lib"
  mv "$tmp/x/torch/include" "$DEST.partial/include"
  mv "$tmp/x/torch/lib/"* "$DEST.partial/lib/"
  find "$tmp/x/nvidia" -name 'lib*.so.12' -exec mv {} "$DEST.partial/lib/" \;
  printf 'void biseld_libtorch_stand_in(void) {}\n' > "$tmp/stub.c"
  cc -shared -fPIC -o "$DEST.partial/lib/libtorch.so" "$tmp/stub.c"
  for f in libtorch_cpu.so libc10.so libgomp.so.1 libcudart.so.12 libcupti.so.12 libtorch.so; do
    [ -f "$DEST.partial/lib/$f" ] || { echo "scripts/libtorch.sh: $f is missing from the wheels" >&2; exit 1; }
  done
  rm -rf "$DEST"
  mv "$DEST.partial" "$DEST"
  log "libtorch (CPU) in $DEST ($(du -sh "$DEST" | cut -f1))"
fi
echo "export LIBTORCH=$DEST"
echo "export LD_LIBRARY_PATH=$DEST/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
