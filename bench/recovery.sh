#!/usr/bin/env bash
# bench/recovery.sh: the daemon's fault matrix against the SimHal (issue 5, "Benchmarks";
# figures in docs/performance.md). For each fault (every kind x JOINTS by default): the
# daemon's machinery in process (SimHal, the control loop at TIME_SCALE, the detector,
# the supervisor with a fresh archive and real `regait evolve` children), the fault
# injected after a warm-up; prints detection latency (ticks from the injection to the
# first diagnosis), whether the diagnosis names the right joint/channel and kind, wall
# time to the first deployment, and the simulated distance on the damaged body before
# and after recovery as a fraction of the genome's distance on the intact body.
#
#   bench/recovery.sh [--genome FILE] [any recovery_matrix option]
#   GENOME=models/genomes/start.genome   the genome the daemon runs (or --genome)
#   JOINTS=knee_l,hip_pitch_r,ankle_pitch_l
#   KINDS=locked,limp,weak,offset,drift,sensor_dead,sensor_noise
#   TIME_SCALE=8  BUDGET_MINUTES=0.5  DETECT_TIMEOUT=30 (robot s)  POPULATION=64
#   BUILD=build   the build directory (bench/recovery_matrix and regait)
#
# Sensor kinds are injected on JOINT.position. Distances are only meaningful for a genome
# that walks: with the placeholder start genome (0.01 m) the fractions print n/a.
set -euo pipefail

cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
BIN="$BUILD/bench/recovery_matrix"
[[ -x "$BIN" ]] || { echo "recovery.sh: $BIN not found; build first (BUILD=dir overrides)" >&2; exit 2; }
[[ -x "$BUILD/regait" ]] || { echo "recovery.sh: $BUILD/regait not found" >&2; exit 2; }

exec nice -n 5 "$BIN" --regait "$BUILD/regait" \
  --genome "${GENOME:-models/genomes/start.genome}" \
  --joints "${JOINTS:-knee_l,hip_pitch_r,ankle_pitch_l}" \
  --kinds "${KINDS:-locked,limp,weak,offset,drift,sensor_dead,sensor_noise}" \
  --time-scale "${TIME_SCALE:-8}" --budget-minutes "${BUDGET_MINUTES:-0.5}" \
  --detect-timeout "${DETECT_TIMEOUT:-30}" --population "${POPULATION:-64}" "$@"
