#!/usr/bin/env bash
# bench/archive_overhead.sh [BUILD_DIR]: the cost of recording an evolution run in the
# genome archive (issue 4: "the overhead of --archive on an evolution run, ratio, same
# seed, one run each way"). Runs `regait evolve` with the same seed and tournaments twice,
# with --no-archive and with --archive (a fresh file), prints both wall times and the
# ratio, and checks that archiving did not change the run (identical stats.csv).
#
#   SEED=1           the seed of both runs
#   TOURNAMENTS=400  tournaments per run
#   CONFIG=default   configuration preset or JSON file (regait evolve --config)
#   THREADS=         evaluation threads (default: regait's, all cores)
#   REPEAT=1         pairs of runs, alternating which goes first; the ratio is of the sums
#
# The target is a ratio below 1.02 (docs/archive.md). On a small shared machine the
# noise between two identical runs can exceed the overhead: use REPEAT=3 or more.
set -euo pipefail

build=${1:-build}
regait="$build/daemon/regait"
[[ -x "$regait" ]] || { echo "archive_overhead.sh: $regait not found (build the regait target)" >&2; exit 2; }
seed=${SEED:-1}
tournaments=${TOURNAMENTS:-400}
config=${CONFIG:-default}
repeat=${REPEAT:-1}
threads=()
[[ -n "${THREADS:-}" ]] && threads=(--threads "$THREADS")

work=$(mktemp -d "${TMPDIR:-/tmp}/regait-archive-overhead.XXXXXX")
trap 'rm -rf "$work"' EXIT

# run NAME ARGS...: one evolution; prints its wall time in seconds
run() {
  local name=$1
  shift
  rm -rf "$work/$name" "$work/$name.db" "$work/$name.db-wal" "$work/$name.db-shm"
  local start end
  start=$(date +%s.%N)
  "$regait" evolve --quiet --seed "$seed" --tournaments "$tournaments" --config "$config" \
    "${threads[@]}" --out "$work/$name" "$@" >/dev/null 2>"$work/$name.err" ||
    { echo "archive_overhead.sh: regait evolve failed:" >&2; cat "$work/$name.err" >&2; exit 1; }
  end=$(date +%s.%N)
  echo "$end - $start" | bc -l
}

echo "archive_overhead.sh: seed $seed, $tournaments tournaments, config $config, $(nproc) cores," \
     "load average $(cut -d' ' -f1-3 /proc/loadavg)"
total_off=0
total_on=0
for ((i = 1; i <= repeat; i++)); do
  if (( i % 2 == 1 )); then
    off=$(run off --no-archive)
    on=$(run on --archive "$work/on.db")
  else
    on=$(run on --archive "$work/on.db")
    off=$(run off --no-archive)
  fi
  cmp -s "$work/off/stats.csv" "$work/on/stats.csv" ||
    { echo "archive_overhead.sh: the archived run differs from the plain one (stats.csv)" >&2; exit 1; }
  rows=$("$regait" archive stats 1 --csv --archive "$work/on.db" | tail -n +2 | wc -l)
  printf 'pair %d: without --archive %.3f s, with --archive %.3f s, ratio %.4f (%d stats rows archived)\n' \
    "$i" "$off" "$on" "$(echo "$on / $off" | bc -l)" "$rows"
  total_off=$(echo "$total_off + $off" | bc -l)
  total_on=$(echo "$total_on + $on" | bc -l)
done
printf 'without --archive %.3f s, with --archive %.3f s, ratio %.4f\n' \
  "$total_off" "$total_on" "$(echo "$total_on / $total_off" | bc -l)"
