#!/usr/bin/env bash
# The GPU job (docs/MODEL.md "GPU job"): train BiSELDnet on fresh data from a corpus pack, on
# a machine with no network and no Rust toolchain, inside a fixed wall time, and leave the
# results in one folder to bring back.
#
#   bash gpu_train.sh --bin ./biseld --pack pack/ --hrtf mit_kemar.hrir --out result/ \
#        --minutes 12 [--device flex|tch|tch-cuda|wgpu|vulkan] [--model trinity-lite|trinity-paper|crnn] \
#        [--init MODEL.biseld | --init RUN_FOLDER] [--valid-files 48] [--work DIR] \
#        [-- more biseld train options, e.g. --batch 16 --lr 5e-4]
#
# Every option can also come from the environment (BISELD, PACK, HRTF, OUT, MINUTES, DEVICE,
# MODEL, INIT, VALID_FILES, WORK, EPOCH_STEPS, CHECKPOINT_MINUTES).
#
# Steps, all inside the wall time counted from the start of this script:
# 1. `biseld corpus unpack` the pack into WORK/corpus (checks every sha256; skipped when WORK
#    already holds this pack's corpus, e.g. on a second call to a warm machine).
# 2. `biseld synth --splits valid` the fixed validation files from the unpacked corpus's valid
#    clips into WORK/binaural/valid: with --valid-files 48 (the default) the 48 files of the
#    campaign's set (a file depends on the seed, split and index only), rendered here rather
#    than carried, because 48 one-minute binaural files are 700 MB as WAV and a lossy codec
#    must not touch binaural cues.
# 3. `biseld train --fresh` (the campaign's data flags: scripts/campaign.sh) with
#    --max-minutes set to the time left, epochs of --epoch-steps steps (default 100) so that
#    epochs end often, a checkpoint every --checkpoint-minutes (default 2); at the deadline
#    a SIGTERM, on which biseld train checkpoints and exits (within one batch).
# 4. OUT/: model.biseld (best validation SELD error), last.biseld, metrics.csv, steps.csv,
#    curve.png, train.log, summary.txt (one line: device, model, steps, epochs, minutes,
#    best validation SELD error), and run/ (the resume state: `--init OUT/run` continues it).
set -euo pipefail
T0=$(date +%s)
here="$(cd "$(dirname "$0")" && pwd)"

BISELD="${BISELD:-}"; PACK="${PACK:-}"; HRTF="${HRTF:-}"; OUT="${OUT:-}"
MINUTES="${MINUTES:-10}"; DEVICE="${DEVICE:-flex}"; MODEL="${MODEL:-trinity-lite}"; INIT="${INIT:-}"
VALID_FILES="${VALID_FILES:-48}"; WORK="${WORK:-}"; EPOCH_STEPS="${EPOCH_STEPS:-100}"
CHECKPOINT_MINUTES="${CHECKPOINT_MINUTES:-2}"
# Seconds kept free at the end: the SIGTERM goes out this long before the deadline.
STOP_GRACE="${STOP_GRACE:-20}"
EXTRA=()
usage() { sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) BISELD="$2"; shift 2 ;;
    --pack) PACK="$2"; shift 2 ;;
    --hrtf) HRTF="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --minutes) MINUTES="$2"; shift 2 ;;
    --device) DEVICE="$2"; shift 2 ;;
    --model) MODEL="$2"; shift 2 ;;
    --init) INIT="$2"; shift 2 ;;
    --valid-files) VALID_FILES="$2"; shift 2 ;;
    --work) WORK="$2"; shift 2 ;;
    --epoch-steps) EPOCH_STEPS="$2"; shift 2 ;;
    --checkpoint-minutes) CHECKPOINT_MINUTES="$2"; shift 2 ;;
    --) shift; EXTRA=("$@"); break ;;
    -h|--help) usage ;;
    *) echo "gpu_train.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -z "$BISELD" ] && { BISELD="$(command -v biseld || true)"; [ -x "$here/biseld" ] && BISELD="$here/biseld"; }
[ -z "$HRTF" ] && [ -f "$here/../public/hrtf/mit_kemar.hrir" ] && HRTF="$here/../public/hrtf/mit_kemar.hrir"
die() { echo "gpu_train.sh: $*" >&2; exit 1; }
[ -n "$BISELD" ] && [ -x "$BISELD" ] || die "no biseld binary: give --bin FILE (built with cargo build --release -p biseld)"
[ -n "$PACK" ] && [ -f "$PACK/pack.json" ] || die "no corpus pack: give --pack DIR (made with biseld corpus pack; it holds pack.json)"
[ -n "$HRTF" ] && [ -f "$HRTF" ] || die "no HRTF file: give --hrtf FILE (public/hrtf/mit_kemar.hrir)"
[ -n "$OUT" ] || die "give --out DIR for the results"
BISELD="$(cd "$(dirname "$BISELD")" && pwd)/$(basename "$BISELD")"
WORK="${WORK:-${TMPDIR:-/tmp}/biseld-gpu-work}"
mkdir -p "$OUT" "$WORK"
DEADLINE=$(( T0 + $(awk -v m="$MINUTES" 'BEGIN { printf "%d", m * 60 }') ))
LOG="$OUT/train.log"
log() { printf '[gpu_train %s +%ds] %s\n' "$(date +%T)" "$(( $(date +%s) - T0 ))" "$*" | tee -a "$LOG" >&2; }
# step NAME COMMAND…: runs a biseld step, its output (without progress lines) into the log.
step() {
  local name="$1"; shift
  local rc=0
  "$@" > "$WORK/$name.log" 2>&1 || rc=$?
  tr '\r' '\n' < "$WORK/$name.log" | grep -Ev '^(unpacked [0-9]|\[)' | tee -a "$LOG" >&2 || true
  [ "$rc" -eq 0 ] || die "$name failed (status $rc; see above and $WORK/$name.log)"
}
: > "$LOG"
log "biseld $("$BISELD" --version 2>/dev/null | head -1), device $DEVICE, model $MODEL, wall time $MINUTES min"

# 1. The corpus, unless WORK holds this pack's already.
pack_sha=$(sha256sum "$PACK/pack.json" | cut -d' ' -f1)
if grep -q "\"pack_manifest_sha256\": \"$pack_sha\"" "$WORK/corpus/corpus.json" 2>/dev/null; then
  log "corpus: $WORK/corpus already holds this pack"
else
  log "biseld corpus unpack --pack $PACK --out $WORK/corpus"
  rm -rf "$WORK/corpus" "$WORK/binaural"
  step unpack "$BISELD" corpus unpack --pack "$PACK" --out "$WORK/corpus"
fi

# 2. The validation files: --files N gives ceil(3N/14) of them, N = floor(14 V / 3).
files=$(( 14 * VALID_FILES / 3 ))
[ "$files" -ge 1 ] || die "--valid-files must be at least 1"
if ! grep -q '"complete": true' "$WORK/binaural/meta.json" 2>/dev/null; then
  log "biseld synth --splits valid --files $files ($VALID_FILES validation files)"
  step synth "$BISELD" synth --corpus "$WORK/corpus" --hrtf "$HRTF" --out "$WORK/binaural" --files "$files" --splits valid
fi

# 3. Training, until the deadline.
RUN="$OUT/run"
args=(train --data "$WORK/binaural" --corpus "$WORK/corpus" --hrtf "$HRTF" --device "$DEVICE"
      --checkpoint-minutes "$CHECKPOINT_MINUTES")
if [ -f "$RUN/ckpt/state.json" ]; then
  log "resuming the run in $RUN"
  args+=(--resume "$RUN")
elif [ -n "$INIT" ] && [ -d "$INIT" ]; then
  [ -f "$INIT/ckpt/state.json" ] && [ -f "$INIT/config.json" ] || die "--init $INIT is a folder but not a run folder (no ckpt/state.json, config.json)"
  log "continuing the run folder $INIT (copied into $RUN)"
  mkdir -p "$RUN/ckpt"
  cp "$INIT/ckpt/"* "$RUN/ckpt/"
  for f in config.json standardization.json metrics.csv steps.csv; do
    [ -f "$INIT/$f" ] && cp "$INIT/$f" "$RUN/"
  done
  args+=(--resume "$RUN")
else
  # The campaign's augmentation and recipe (scripts/campaign.sh, models/campaign/README.md).
  args+=(--out "$RUN" --fresh --model "$MODEL" --epoch-steps "$EPOCH_STEPS" --mirror --active-weight 4)
  [ -n "$INIT" ] && { [ -f "$INIT" ] || die "--init $INIT: no such model file or run folder"; args+=(--init "$INIT"); }
fi
left=$(( DEADLINE - $(date +%s) - STOP_GRACE ))
[ "$left" -gt 5 ] || die "no time left to train after unpacking and synthesis ($MINUTES min wall time)"
args+=(--max-minutes "$(awk -v s="$left" 'BEGIN { printf "%.3f", s / 60 }')")
log "biseld ${args[*]} ${EXTRA[*]:-}"
"$BISELD" "${args[@]}" "${EXTRA[@]}" >>"$LOG" 2>&1 &
pid=$!
trap 'kill -TERM "$pid" 2>/dev/null || true' TERM INT
# Stop at the deadline: SIGTERM (a checkpoint, then exit); SIGKILL if that takes over a minute.
stop_at=$(( DEADLINE - STOP_GRACE ))
while kill -0 "$pid" 2>/dev/null && [ "$(date +%s)" -lt "$stop_at" ]; do sleep 1; done
if kill -0 "$pid" 2>/dev/null; then
  log "deadline: SIGTERM to biseld train (it checkpoints and stops)"
  kill -TERM "$pid" 2>/dev/null || true
  for _ in $(seq 60); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
  kill -0 "$pid" 2>/dev/null && { log "still running a minute after SIGTERM: SIGKILL"; kill -KILL "$pid" 2>/dev/null || true; }
fi
rc=0; wait "$pid" || rc=$?
trap - TERM INT
[ "$rc" -eq 0 ] || log "biseld train exited with status $rc"

# 4. Results.
for f in metrics.csv steps.csv curve.png last.biseld; do [ -f "$RUN/$f" ] && cp "$RUN/$f" "$OUT/$f"; done
if [ -f "$RUN/best.biseld" ]; then cp "$RUN/best.biseld" "$OUT/model.biseld"; fi
epochs=0; best=nan; best_epoch=-; train_min=0
if [ -f "$OUT/metrics.csv" ]; then
  read -r epochs best best_epoch train_min < <(awk -F, 'NR > 1 && $1 != "" {
      n++; if (best == "" || $9 + 0 < best + 0) { best = $9; be = $1 }; t = $11 }
      END { if (n == 0) print 0, "nan", "-", 0; else printf "%d %s %s %.2f\n", n, best, be, t / 60 }' "$OUT/metrics.csv")
fi
steps=$(awk -F, 'NR > 1 { s = $1 } END { print s + 0 }' "$RUN/steps.csv" 2>/dev/null || echo 0)
wall=$(awk -v s="$(( $(date +%s) - T0 ))" 'BEGIN { printf "%.2f", s / 60 }')
summary="device=$DEVICE model=$MODEL steps=$steps epochs=$epochs train_minutes=$train_min wall_minutes=$wall best_val_seld=$best best_epoch=$best_epoch"
echo "$summary" > "$OUT/summary.txt"
log "$summary"
[ -f "$OUT/model.biseld" ] || die "no epoch completed in $MINUTES min: no model file (the checkpoint in $RUN resumes; give more --minutes or fewer --epoch-steps)"
log "results in $OUT: model.biseld, metrics.csv, curve.png, summary.txt; resume state in $RUN"
