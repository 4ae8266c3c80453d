#!/usr/bin/env bash
# bench/api_load.sh [BUILD_DIR]: wrk on loopback against GET /api/status while the
# daemon's loop runs at 125 Hz (real time) and a recovery child evolves (knee_l:locked
# injected after 3 s on the knee-swinging genome). Prints requests/s, latency p99, and
# the loop's deadline misses during the load (from /metrics before and after; target 0).
#
#   API_LOAD_SECONDS=20   length of the wrk run
#   API_LOAD_CONNECTIONS=16, API_LOAD_THREADS=2   wrk's -c and -t
#   API_LOAD_SLOW=0       slow clients held open meanwhile (issue 13): half send the start
#                         of a request and then a byte a second, half nothing; each one the
#                         server closes (its header deadline) is opened again at once
#
# Needs wrk (packaging/install-deps.sh installs it). The figures are in docs/api.md.
set -euo pipefail

build=${1:-build}
regait="$build/regait"
[[ -x "$regait" ]] || { echo "api_load.sh: $regait not found (build first)" >&2; exit 2; }
command -v wrk >/dev/null || { echo "api_load.sh: wrk not installed (packaging/install-deps.sh)" >&2; exit 2; }
seconds=${API_LOAD_SECONDS:-20}
connections=${API_LOAD_CONNECTIONS:-16}
threads=${API_LOAD_THREADS:-2}
slow=${API_LOAD_SLOW:-0}

work=$(mktemp -d)
daemon_pid=""
slow_pid=""
cleanup() {
  [[ -n "$slow_pid" ]] && kill "$slow_pid" 2>/dev/null && wait "$slow_pid" 2>/dev/null
  [[ -n "$daemon_pid" ]] && kill "$daemon_pid" 2>/dev/null && wait "$daemon_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 143' TERM INT  # so that a signal runs the EXIT trap too (bash does not, for an untrapped one)

# the knee-swinging genome (tests/daemon/recovery_test.cpp): its locked knee is diagnosed
printf '10, 10, 4, 22,\n22, 2, 2, 14,\n' > "$work/swing.genome"
cat > "$work/daemon.json" <<JSON
{"rate_hz": 125, "time_scale": 1, "archive": "$work/archive.db", "genome": "$work/swing.genome",
 "summary_interval_s": 5,
 "recovery": {"budget_minutes": 10, "population": 64, "work_dir": "$work/recovery"},
 "api": {"port": 0}}
JSON
"$regait" daemon --config "$work/daemon.json" --inject knee_l:locked --inject-after 3 2> "$work/daemon.log" &
daemon_pid=$!

wait_for() {  # wait_for PATTERN SECONDS
  for _ in $(seq $(( $2 * 10 ))); do
    grep -q "$1" "$work/daemon.log" && return 0
    kill -0 "$daemon_pid" 2>/dev/null || { cat "$work/daemon.log" >&2; exit 1; }
    sleep 0.1
  done
  echo "api_load.sh: no '$1' in the daemon's log after $2 s" >&2
  cat "$work/daemon.log" >&2
  exit 1
}
wait_for "event=api.listening" 60
port=$(sed -n 's/.*event=api.listening address=[^ ]* port=\([0-9]*\).*/\1/p' "$work/daemon.log" | head -1)
wait_for "event=recovery.child_started" 120
child=$(sed -n 's/.*event=recovery.child_started pid=\([0-9]*\).*/\1/p' "$work/daemon.log" | head -1)

metric() {  # metric NAME: its value from /metrics
  curl -s "http://127.0.0.1:$port/metrics" | awk -v n="$1" '$1 == n { print $2 }'
}
# The slow clients: bash's /dev/tcp, one file descriptor each, for at most the run + 30 s.
slow_clients() {
  trap '' PIPE  # a write to a connection the server closed fails instead of killing us
  local fds=() i fd end=$(( SECONDS + seconds + 30 ))
  open_slow() {  # open_slow I: connection I (again)
    exec {fd}<>"/dev/tcp/127.0.0.1/$port" 2>/dev/null || return 1
    fds[$1]=$fd
    (( $1 % 2 == 0 )) && printf 'GET /api/status HTTP/1.1\r\nX-Slow: ' >&"$fd" 2>/dev/null
    return 0
  }
  for (( i = 0; i < slow; i++ )); do open_slow "$i" || return 1; done
  while (( SECONDS < end )); do
    sleep 1
    for (( i = 0; i < slow; i++ )); do
      fd=${fds[i]}
      if (( i % 2 == 0 )); then
        printf a >&"$fd" 2>/dev/null && continue
      else
        read -r -t 0 -u "$fd" || continue  # readable: the server closed it
      fi
      exec {fd}>&-  # closed by the server: open it again
      open_slow "$i"
    done
  done
}
if (( slow > 0 )); then
  ulimit -n "$(ulimit -Hn)"
  slow_clients &
  slow_pid=$!
  sleep 2  # all open
fi
timeouts_before=$(metric regait_api_timeouts_total)
open_during=$(metric regait_api_connections_open)
misses_before=$(metric regait_deadline_misses_total)
ticks_before=$(metric regait_ticks_total)
wrk -t"$threads" -c"$connections" -d"${seconds}s" --latency "http://127.0.0.1:$port/api/status" > "$work/wrk.txt"
misses_after=$(metric regait_deadline_misses_total)
ticks_after=$(metric regait_ticks_total)
timeouts_after=$(metric regait_api_timeouts_total)
kill -0 "$child" 2>/dev/null && child_state="evolving (pid $child)" || child_state="ended during the run"

requests=$(awk '/^Requests\/sec:/ { print $2 }' "$work/wrk.txt")
p99=$(awk '$1 == "99%" { print $2 }' "$work/wrk.txt")
errors=$(grep -E "Non-2xx|Socket errors" "$work/wrk.txt" || true)
echo "api_load.sh: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
echo "wrk -t$threads -c$connections -d${seconds}s GET /api/status"
echo "  requests/s:        $requests"
echo "  latency p99:       $p99"
[[ -n "$errors" ]] && echo "  errors:            $errors"
echo "  loop ticks:        $(( ticks_after - ticks_before )) during the load (125 Hz)"
echo "  deadline misses:   $(( misses_after - misses_before )) during the load (total $misses_after)"
echo "  recovery child:    $child_state"
if (( slow > 0 )); then
  echo "  slow clients:      $slow held open (server: $open_during connections open before the load)"
  echo "  header timeouts:   $(( ${timeouts_after%.*} - ${timeouts_before%.*} )) during the load"
fi
