#!/usr/bin/env bash
# bench/archive_overhead.sh [BUILD_DIR]: the cost of recording an evolution run in the
# genome archive (issue 4: "the overhead of --archive on an evolution run, ratio, same
# seed, one run each way"). Runs `regait evolve` with the same seed and tournaments twice,
# with --no-archive and with --archive (a fresh file), prints both times and the
# ratios of wall time and of CPU time (steadier on a loaded machine), and checks that
# archiving did not change the run (identical stats.csv).
#
#   SEED=1           the seed of both runs
#   TOURNAMENTS=400  tournaments per run
#   CONFIG=default   configuration preset or JSON file (regait evolve --config)
#   THREADS=         evaluation threads (default: regait's, all cores)
#   REPEAT=1         pairs of runs, alternating which goes first; the ratio is of the sums
#
# The target is a ratio below 1.02 (docs/archive.md). On a small shared machine the
# noise between two identical runs can exceed the overhead (use REPEAT=3 or more); the
# script also prints the time regait itself measured in its archive calls (summary.json
# "archive_s": opening, queueing rows, the last flush and ending the run), which noise
# does not blur.
set -euo pipefail

build=${1:-build}
regait="$build/regait"
[[ -x "$regait" ]] || { echo "archive_overhead.sh: $regait not found (build the regait target)" >&2; exit 2; }
seed=${SEED:-1}
tournaments=${TOURNAMENTS:-400}
config=${CONFIG:-default}
repeat=${REPEAT:-1}
threads=()
[[ -n "${THREADS:-}" ]] && threads=(--threads "$THREADS")

work=$(mktemp -d "${TMPDIR:-/tmp}/regait-archive-overhead.XXXXXX")
trap 'rm -rf "$work"' EXIT

# run NAME ARGS...: one evolution; prints its wall time and its CPU time (user + system,
# all threads, the archive's writer thread included) in seconds
run() {
  local name=$1
  shift
  rm -rf "$work/$name" "$work/$name.db" "$work/$name.db-wal" "$work/$name.db-shm"
  local times
  times=$( { TIMEFORMAT='%R %U %S'; time "$regait" evolve --quiet --seed "$seed" \
      --tournaments "$tournaments" --config "$config" "${threads[@]}" --out "$work/$name" "$@" \
      >/dev/null 2>"$work/$name.err"; } 2>&1 ) ||
    { echo "archive_overhead.sh: regait evolve failed:" >&2; cat "$work/$name.err" >&2; exit 1; }
  read -r wall user sys <<<"$times"
  echo "$wall $(echo "$user + $sys" | bc -l)"
}

echo "archive_overhead.sh: seed $seed, $tournaments tournaments, config $config, $(nproc) cores," \
     "load average $(cut -d' ' -f1-3 /proc/loadavg)"
wall_off=0 wall_on=0 cpu_off=0 cpu_on=0
for ((i = 1; i <= repeat; i++)); do
  if (( i % 2 == 1 )); then
    read -r w_off c_off <<<"$(run off --no-archive)"
    read -r w_on c_on <<<"$(run on --archive "$work/on.db")"
  else
    read -r w_on c_on <<<"$(run on --archive "$work/on.db")"
    read -r w_off c_off <<<"$(run off --no-archive)"
  fi
  if ! cmp -s "$work/off/stats.csv" "$work/on/stats.csv"; then
    trap - EXIT
    echo "archive_overhead.sh: the archived run differs from the plain one (stats.csv), kept in $work:" >&2
    diff "$work/off/stats.csv" "$work/on/stats.csv" | head -5 >&2
    exit 1
  fi
  rows=$("$regait" archive stats 1 --csv --archive "$work/on.db" | tail -n +2 | wc -l)
  printf 'pair %d: wall %.3f s -> %.3f s (ratio %.4f), cpu %.3f s -> %.3f s (ratio %.4f); %d stats rows archived\n' \
    "$i" "$w_off" "$w_on" "$(echo "$w_on / $w_off" | bc -l)" \
    "$c_off" "$c_on" "$(echo "$c_on / $c_off" | bc -l)" "$rows"
  # the evolution loop's own time in the archive calls, measured by regait itself
  in_archive=$(sed -n 's/.*"archive_s": *\([0-9.eE+-]*\).*/\1/p' "$work/on/summary.json")
  elapsed=$(sed -n 's/.*"elapsed_s": *\([0-9.eE+-]*\).*/\1/p' "$work/on/summary.json")
  written=$(sed -n 's/.*"archive_rows": *\([0-9]*\).*/\1/p' "$work/on/summary.json")
  printf '        in the archive calls: %.4f s of %.3f s (%.3f%%), %d rows written by the writer thread\n' \
    "$in_archive" "$elapsed" "$(echo "100 * $in_archive / $elapsed" | bc -l)" "$written"
  wall_off=$(echo "$wall_off + $w_off" | bc -l) wall_on=$(echo "$wall_on + $w_on" | bc -l)
  cpu_off=$(echo "$cpu_off + $c_off" | bc -l) cpu_on=$(echo "$cpu_on + $c_on" | bc -l)
done
printf 'without --archive: wall %.3f s, cpu %.3f s\n' "$wall_off" "$cpu_off"
printf 'with --archive:    wall %.3f s, cpu %.3f s\n' "$wall_on" "$cpu_on"
printf 'ratio (with / without): wall %.4f, cpu %.4f\n' \
  "$(echo "$wall_on / $wall_off" | bc -l)" "$(echo "$cpu_on / $cpu_off" | bc -l)"
