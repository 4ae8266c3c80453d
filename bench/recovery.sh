#!/usr/bin/env bash
# bench/recovery.sh: the daemon's fault matrix against the SimHal (issue 12; figures in
# docs/performance.md). For each fault: the daemon's machinery in process (SimHal, the
# control loop at TIME_SCALE, the detector, the supervisor with a fresh archive and real
# `regait evolve` children), the fault injected after WARMUP s of walking; reports the
# detection latency, the diagnosis, the wall time to the first deployment, and the 20-s
# evaluation on the injected (true) body of the genome the daemon ran before the fault,
# 60 s of wall time after it, and at the end of the recovery budget.
#
#   bench/recovery.sh [--json] [--faults "SPEC;SPEC"] [--budget-minutes M] [any recovery_matrix option]
#
# The default is issue 12's matrix M: each of the 10 leg joints x {locked (where it
# stands), limp, weak@0.3, weak@0.6, offset@+20, offset@-20}, plus each shoulder locked;
# time scale 1, the daemon's default recovery (10 minutes, the preset's population).
#   GENOME=models/genomes/start.genome   TIME_SCALE=1  WARMUP=10  BUDGET_MINUTES=10
#   BUILD=build   the build directory (bench/recovery_matrix and regait)
#   SEED_ARCHIVE=FILE   each fault starts from a copy of this archive (a repertoire build's)
# A fault takes WARMUP s + the budget of wall time: the full matrix M is 62 faults.
set -euo pipefail

cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
BIN="$BUILD/bench/recovery_matrix"
[[ -x "$BIN" ]] || { echo "recovery.sh: $BIN not found; build first (BUILD=dir overrides)" >&2; exit 2; }
[[ -x "$BUILD/regait" ]] || { echo "recovery.sh: $BUILD/regait not found" >&2; exit 2; }

matrix_m() {
  local specs=() j
  for j in hip_roll_l hip_pitch_l knee_l ankle_pitch_l ankle_roll_l hip_roll_r hip_pitch_r knee_r ankle_pitch_r ankle_roll_r; do
    specs+=("$j:locked" "$j:limp" "$j:weak@0.3" "$j:weak@0.6" "$j:offset@20" "$j:offset@-20")
  done
  specs+=("shoulder_l:locked" "shoulder_r:locked")
  local IFS=';'
  echo "${specs[*]}"
}

args=("$@")
has_faults=0
for a in "$@"; do [[ "$a" == --faults || "$a" == --faults=* || "$a" == --kinds* || "$a" == --joints* ]] && has_faults=1; done
(( has_faults )) || args=(--faults "$(matrix_m)" "${args[@]}")
[[ -n "${SEED_ARCHIVE:-}" ]] && args=(--seed-archive "$SEED_ARCHIVE" "${args[@]}")

exec nice -n 5 "$BIN" --regait "$BUILD/regait" \
  --genome "${GENOME:-models/genomes/start.genome}" \
  --time-scale "${TIME_SCALE:-1}" --warmup "${WARMUP:-10}" --budget-minutes "${BUDGET_MINUTES:-10}" \
  "${args[@]}"
