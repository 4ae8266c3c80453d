#!/usr/bin/env bash
# bench/run.sh [BUILD_DIR]: runs every benchmark program of a build (BUILD_DIR/bench/
# *_bench and bench_*) and prints its figures; `make bench` calls it.
#
#   BENCH_FILTER=regex   passed as --benchmark_filter (default: all)
#   BENCH_MIN_TIME=0.2   seconds per benchmark (--benchmark_min_time); the machine is
#                        small and shared, so runs are kept short
#   BENCH_OUT=DIR        also write each program's JSON results to DIR/<name>.json
#                        (default BUILD_DIR/bench/results)
#
# The figures and how to read them are in docs/performance.md.
set -euo pipefail

build=${1:-build}
dir="$build/bench"
[[ -d "$dir" ]] || { echo "run.sh: $dir not found (configure with -DREGAIT_BENCH=ON and build)" >&2; exit 2; }
out=${BENCH_OUT:-$dir/results}
mkdir -p "$out"

programs=()
for p in "$dir"/*_bench "$dir"/bench_*; do
  [[ -f "$p" && -x "$p" ]] && programs+=("$p")
done
(( ${#programs[@]} )) || { echo "run.sh: no benchmark programs in $dir" >&2; exit 2; }

# Google Benchmark < 1.8 takes a plain number of seconds, >= 1.8 wants a suffix.
min_time=${BENCH_MIN_TIME:-0.2}
args=()
if "${programs[0]}" --benchmark_list_tests --benchmark_min_time="${min_time}s" >/dev/null 2>&1; then
  args+=(--benchmark_min_time="${min_time}s")
else
  args+=(--benchmark_min_time="$min_time")
fi
[[ -n "${BENCH_FILTER:-}" ]] && args+=(--benchmark_filter="$BENCH_FILTER")

echo "run.sh: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg); figures are noisy on shared machines"
status=0
for p in "${programs[@]}"; do
  name=$(basename "$p")
  echo
  echo "=== $name"
  if ! "$p" "${args[@]}" --benchmark_counters_tabular=false \
       --benchmark_out="$out/$name.json" --benchmark_out_format=json; then
    echo "run.sh: $name failed" >&2
    status=1
  fi
done
echo
echo "run.sh: JSON results in $out"
exit $status
