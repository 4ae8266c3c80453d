#!/usr/bin/env bash
# fuzz/run.sh [TARGET...]: builds the libFuzzer targets (fuzz/CMakeLists.txt) with clang
# in build-fuzz/ and runs each for FUZZ_SECONDS (default 120), one at a time at nice 10;
# prints each target's executions, executions per second and crashes. `make fuzz` runs
# it after installing clang and libFuzzer's runtime if they are missing
# (packaging/install-deps.sh fuzz). Exits 1 if a target crashed (its input is kept in
# build-fuzz/crashes/), 2 if it cannot build.
#
#   FUZZ_SECONDS=600 fuzz/run.sh genome     one target for ten minutes
#   FUZZ_RUNS=10000000 fuzz/run.sh router   one target for ten million executions (or
#                                           FUZZ_SECONDS, default then 86400, if sooner)
#   FUZZ_JOBS=2                             build jobs (default: nproc)
#   FUZZ_ARGS="-max_len=512"                more libFuzzer flags, for every target
#
# Each target's corpus grows in build-fuzz/corpus/TARGET (kept between runs); the seeds
# are fuzz/corpus/TARGET plus the project's own files (models/, models/genomes/,
# packaging/regait.json), copied afresh each run.
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/build-fuzz"
runs=${FUZZ_RUNS:-}
seconds=${FUZZ_SECONDS:-$([[ -n $runs ]] && echo 86400 || echo 120)}
jobs=${FUZZ_JOBS:-$(nproc)}
all_targets=(genome model fault_set daemon_config router dynamixel_packet)
targets=("$@")
[[ ${#targets[@]} -eq 0 ]] && targets=("${all_targets[@]}")

# Per target: extra libFuzzer flags. The model parser is fed files of ~10 KB (elvina.json).
declare -A target_args=(
  [genome]="-max_len=4096"
  [model]="-max_len=16384"
  [fault_set]="-max_len=512"
  [daemon_config]="-max_len=4096"
  [router]="-max_len=4096"
  [dynamixel_packet]="-max_len=512"
)

clang=${FUZZ_CXX:-clang++}
if ! command -v "$clang" >/dev/null; then
  echo "fuzz: $clang not found. The fuzz targets need clang with libFuzzer:" >&2
  echo "      apt-get install clang libclang-rt-14-dev   (or: make fuzz, which installs them)" >&2
  exit 2
fi
# libFuzzer's runtime is a separate Debian package (libclang-rt-N-dev): try a link.
probe=$(mktemp -d)
trap 'rm -rf "$probe"' EXIT
printf 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }\n' > "$probe/p.cpp"
if ! "$clang" -fsanitize=fuzzer,address,undefined "$probe/p.cpp" -o "$probe/p" 2> "$probe/err"; then
  echo "fuzz: $clang cannot link a libFuzzer program (-fsanitize=fuzzer,address,undefined):" >&2
  sed 's/^/      /' "$probe/err" | head -5 >&2
  echo "      Debian: apt-get install libclang-rt-14-dev (the runtime of $("$clang" --version | head -1))" >&2
  exit 2
fi

echo "fuzz: building the targets with $("$clang" --version | head -1) in build-fuzz/"
mkdir -p "$build"
if [[ ! -f "$build/build.ninja" ]]; then
  cmake -S "$root/fuzz" -B "$build" -G Ninja -DCMAKE_CXX_COMPILER="$clang" > "$build/configure.log" 2>&1 ||
    { cat "$build/configure.log" >&2; echo "fuzz: configuring build-fuzz/ failed" >&2; exit 2; }
fi
targets_to_build=()
for t in "${targets[@]}"; do targets_to_build+=("${t}_fuzz"); done
nice -n 10 cmake --build "$build" -j "$jobs" --target "${targets_to_build[@]}" > "$build/build.log" 2>&1 ||
  { tail -40 "$build/build.log" >&2; echo "fuzz: building failed (whole log: build-fuzz/build.log)" >&2; exit 2; }

seed_files() {  # seed_files TARGET: the project's own files that seed it
  case "$1" in
    genome) ls "$root"/models/genomes/*.genome ;;
    model) ls "$root"/models/*.json ;;
    daemon_config) ls "$root"/packaging/regait.json ;;
    *) ;;
  esac
}

crashed=0
summary=()
for t in "${targets[@]}"; do
  binary="$build/${t}_fuzz"
  [[ -x "$binary" ]] || { echo "fuzz: no target $t (one of: ${all_targets[*]})" >&2; exit 2; }
  corpus="$build/corpus/$t"
  seeds="$build/seeds/$t"
  mkdir -p "$corpus" "$build/crashes"
  rm -rf "$seeds" && mkdir -p "$seeds"
  [[ -d "$root/fuzz/corpus/$t" ]] && cp "$root/fuzz/corpus/$t"/* "$seeds"/ 2>/dev/null
  for f in $(seed_files "$t"); do cp "$f" "$seeds"/; done
  log="$build/$t.log"
  echo "fuzz: $t for ${runs:+$runs executions or }${seconds} s (log: build-fuzz/$t.log)"
  started=$SECONDS
  # shellcheck disable=SC2086
  nice -n 10 "$binary" "$corpus" "$seeds" -max_total_time="$seconds" ${runs:+-runs=$runs} -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$build/crashes/$t-" ${target_args[$t]} ${FUZZ_ARGS:-} > "$log" 2>&1
  status=$?
  executed=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  artifact=$(sed -n 's/.*Test unit written to \(.*\)$/\1/p' "$log" | tail -1)
  if [[ $status -eq 72 ]]; then  # libFuzzer's -interrupted_exitcode: SIGINT or SIGTERM, no crash
    line="$t: interrupted after ${executed:-?} executions in $((SECONDS - started)) s, ${rate:-?} exec/s, 0 crashes"
  elif [[ $status -ne 0 ]]; then
    crashed=1
    reason=$(grep -m1 -E "ERROR: (AddressSanitizer|libFuzzer)|runtime error:|fuzz check failed|uncaught exception|terminate called" "$log")
    line="$t: CRASH after ${executed:-?} executions (${rate:-?}/s): ${reason:-exit $status}; input: ${artifact:-none}"
  else
    line="$t: ${executed:-?} executions in $((SECONDS - started)) s, ${rate:-?} exec/s, 0 crashes, corpus $(ls "$corpus" | wc -l) inputs"
  fi
  echo "  $line"
  summary+=("$line")
done

echo "fuzz: summary (${runs:+$runs executions or }${seconds} s per target)"
printf '  %s\n' "${summary[@]}"
exit $crashed
