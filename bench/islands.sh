#!/usr/bin/env bash
# bench/islands.sh: what a second rank buys (issue 17, docs/cluster.md). Two measurements:
#
#   speed (default): evaluations per second of one rank (`regait evolve --threads 1`)
#     against two (`mpirun -np 2 regait evolve --islands --threads 1`, twice the
#     tournaments), alternated PAIRS times in one run, the default configuration; prints
#     each pair's ratio and the median.
#   walker (MODE=walker): for each seed, how many evaluations until the best genome walks
#     WALK_M (0.5) m in 20 s: one population of POPULATION on two threads against
#     2 islands of POPULATION/2 (mpirun -np 2), each run stopped there (--until-distance)
#     or after CAP tournaments; read off each run's stats.csv (its evaluations column at
#     the first row whose best walks WALK_M). Counts, not times: the machine's load does
#     not change them.
#
#   BUILD=build  PAIRS=3  TOURNAMENTS=250 (per rank)  SEEDS="1 2 3"  CAP=30000
#   POPULATION=800  WALK_M=0.5  RUNS=runs/islands
#   ISLAND_ARGS="--migration-interval 200 --migrants 2"   more flags for the island runs
#   ONE=0   walker mode: the island runs only (one population's counts do not depend on
#           the island flags, and the same seed gives the same count on any machine)
#
# Needs mpirun (openmpi-bin) and a regait built with MPI.
set -euo pipefail

cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
REGAIT="$BUILD/regait"
RUNS=${RUNS:-runs/islands}
MODE=${MODE:-speed}
[[ -x "$REGAIT" ]] || { echo "islands.sh: $REGAIT not found; build first" >&2; exit 2; }
command -v mpirun >/dev/null || { echo "islands.sh: mpirun not found (apt-get install openmpi-bin)" >&2; exit 2; }
MPIRUN=(mpirun -np 2 --oversubscribe)
[[ "$(id -u)" = 0 ]] && MPIRUN+=(--allow-run-as-root)
mkdir -p "$RUNS"

field() {  # field FILE KEY: a number from summary.json
  sed -n "s/^  \"$2\": \\([0-9.e+-]*\\),*$/\\1/p" "$1"
}

if [[ "$MODE" = speed ]]; then
  PAIRS=${PAIRS:-3}
  T=${TOURNAMENTS:-250}
  ratios=()
  printf '%-5s %14s %14s %7s\n' pair "1 rank evals/s" "2 ranks evals/s" ratio
  for p in $(seq 1 "$PAIRS"); do
    "$REGAIT" evolve --threads 1 --tournaments "$T" --seed "$p" --no-archive --quiet --out "$RUNS/one-$p" 2>/dev/null
    "${MPIRUN[@]}" "$REGAIT" evolve --islands --threads 1 --tournaments $((2 * T)) --seed "$p" --no-archive --quiet \
      --out "$RUNS/two-$p" 2>/dev/null
    one=$(awk -v e="$(field "$RUNS/one-$p/summary.json" evaluations)" -v s="$(field "$RUNS/one-$p/summary.json" elapsed_s)" 'BEGIN{printf "%.2f", e/s}')
    two=$(awk -v e="$(field "$RUNS/two-$p/summary.json" evaluations)" -v s="$(field "$RUNS/two-$p/summary.json" elapsed_s)" 'BEGIN{printf "%.2f", e/s}')
    ratio=$(awk -v a="$one" -v b="$two" 'BEGIN{printf "%.3f", b/a}')
    ratios+=("$ratio")
    printf '%-5s %14s %14s %7s\n' "$p" "$one" "$two" "$ratio"
  done
  printf 'median ratio %s (load average before: %s)\n' \
    "$(printf '%s\n' "${ratios[@]}" | sort -n | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')" "$(cut -d' ' -f1 /proc/loadavg)"
  exit 0
fi

SEEDS=${SEEDS:-"1 2 3"}
CAP=${CAP:-30000}
POPULATION=${POPULATION:-800}
WALK_M=${WALK_M:-0.5}
first_walker() {  # the evaluations column of the first row whose best walks WALK_M
  awk -F, -v m="$WALK_M" 'NR > 1 && $5 >= m { print $6; found = 1; exit } END { if (!found) print "-" }' "$1"
}
printf '%-5s %22s %22s\n' seed "one population: evals" "2 islands: evals"
read -r -a island_args <<< "${ISLAND_ARGS:-}"
for s in $SEEDS; do
  one="-"
  if [[ "${ONE:-1}" != 0 ]]; then
    "$REGAIT" evolve --threads 2 --population "$POPULATION" --until-distance "$WALK_M" --tournaments "$CAP" \
      --seed "$s" --no-archive --quiet --out "$RUNS/walker-one-$s" 2>/dev/null
    one=$(first_walker "$RUNS/walker-one-$s/stats.csv")
  fi
  "${MPIRUN[@]}" "$REGAIT" evolve --islands --threads 1 --population "$POPULATION" --until-distance "$WALK_M" \
    --tournaments "$CAP" --seed "$s" "${island_args[@]}" --no-archive --quiet --out "$RUNS/walker-two-$s" 2>/dev/null
  printf '%-5s %22s %22s\n' "$s" "$one" "$(first_walker "$RUNS/walker-two-$s/stats.csv")"
done
