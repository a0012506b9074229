#!/usr/bin/env bash
# The training campaign (docs/MODEL.md "Fresh data every step"): one resumable run of
# trinity-lite on fresh data, carried across machines and restarts through the resume state
# committed in models/campaign/ (weights, Adam state, progress, standardization, config,
# metrics, the loss of every step: a few MB).
#
#   bash scripts/campaign.sh resume [FLAGS]  # build what is missing, then continue the run
#                                     # (foreground; SIGTERM or Ctrl-C: checkpoint and stop);
#                                     # FLAGS go to `biseld train` (e.g. --room-fraction 0.5)
#   bash scripts/campaign.sh save     # copy the run's resume state into models/campaign/
#
# On a fresh machine `resume` builds the CLI (cargo build --release -p biseld), the corpus
# (biseld corpus build, about 2 min) and the validation/test files (biseld synth, about
# 1 min), copies models/campaign/ into the run folder, and resumes it there.
# Environment: RUN (run folder, default $HOME/biseld-runs/campaign), DATA (default data/),
# BIN (a biseld binary to use instead of building one), RAYON_NUM_THREADS (default 2),
# MAX_MINUTES (stop after this many minutes, default: run until stopped).
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-resume}"
RUN="${RUN:-$HOME/biseld-runs/campaign}"
DATA="${DATA:-data}"
STATE=models/campaign
log() { printf '[campaign %s] %s\n' "$(date +%T)" "$*"; }

save() {
  [ -f "$RUN/ckpt/state.json" ] || { echo "no checkpoint in $RUN/ckpt: nothing to save" >&2; exit 1; }
  mkdir -p "$STATE/ckpt"
  cp "$RUN/ckpt/model.bpk" "$RUN/ckpt/optim.bpk" "$RUN/ckpt/state.json" "$STATE/ckpt/"
  cp "$RUN/config.json" "$RUN/standardization.json" "$RUN/metrics.csv" "$STATE/"
  [ -f "$RUN/curve.png" ] && cp "$RUN/curve.png" "$STATE/curve.png"
  [ -f "$RUN/steps.csv" ] && cp "$RUN/steps.csv" "$STATE/steps.csv"
  log "saved the resume state of $RUN into $STATE/ ($(du -sh "$STATE" | cut -f1)): commit it"
}

resume() {
  if [ -z "${BIN:-}" ]; then
    log "cargo build --release -p biseld"
    cargo build --release -p biseld
    BIN="${CARGO_TARGET_DIR:-target}/release/biseld"
  fi
  if [ ! -f "$DATA/corpus/corpus.json" ]; then
    log "biseld corpus build --out $DATA/corpus"
    "$BIN" corpus build --out "$DATA/corpus"
  fi
  # Always: a complete set is left as it is, an older one gains the splits it lacks
  # (valid-recorded, which the run validates on).
  log "biseld synth --out $DATA/binaural (the validation and test files)"
  "$BIN" synth --corpus "$DATA/corpus" --hrtf public/hrtf/mit_kemar.hrir --out "$DATA/binaural"

  if [ ! -f "$RUN/ckpt/state.json" ]; then
    [ -f "$STATE/ckpt/state.json" ] || { echo "$STATE holds no resume state" >&2; exit 1; }
    log "copying the committed resume state $STATE into $RUN"
    mkdir -p "$RUN/ckpt"
    cp "$STATE/ckpt/"* "$RUN/ckpt/"
    cp "$STATE/config.json" "$STATE/standardization.json" "$STATE/metrics.csv" "$RUN/"
    [ -f "$STATE/steps.csv" ] && cp "$STATE/steps.csv" "$RUN/"
  fi
  local more=()
  [ -n "${MAX_MINUTES:-}" ] && more=(--max-minutes "$MAX_MINUTES")
  log "resuming $RUN (checkpoints every 10 min; SIGTERM checkpoints and stops)"
  RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-2}" "$BIN" train --data "$DATA/binaural" --resume "$RUN" \
    --corpus "$DATA/corpus" --hrtf public/hrtf/mit_kemar.hrir "${more[@]}" "$@"
}

shift || true
case "$what" in
  resume) resume "$@" ;;
  save) save ;;
  *) echo "usage: scripts/campaign.sh resume|save" >&2; exit 2 ;;
esac
