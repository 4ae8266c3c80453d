#!/usr/bin/env bash
# bench/walk.sh: does the default configuration evolve walking? (issue 2, "The result
# that matters"). For each seed: `regait evolve --seed S --minutes M --out runs/walk-S`,
# then replays of runs/walk-S/best.genome (20 s and 60 s, with the config.json beside
# it) and robustness replays on model copies it was not evolved on (friction x0.8 and
# x1.2, every body mass x1.1; the copies are written with python3). Prints one table.
#
#   SEEDS="1 2 3 4 5"  seeds to run (default 1..5)
#   MINUTES=30         minutes of evolution per seed
#   BUILD=build        build directory holding regait
#   RUNS=runs          where the runs go (RUNS/walk-S)
#   THREADS=           passed as --threads if set (default: regait's, all cores)
#   REPLAY_ONLY=1      skip evolution; tabulate existing RUNS/walk-S
#
# Run from anywhere; paths are taken relative to the repository root.
# Needs python3 (JSON parsing and the model copies).
set -euo pipefail

cd "$(dirname "$0")/.."
SEEDS=${SEEDS:-"1 2 3 4 5"}
MINUTES=${MINUTES:-30}
BUILD=${BUILD:-build}
RUNS=${RUNS:-runs}
REGAIT="$BUILD/regait"
[[ -x "$REGAIT" ]] || { echo "walk.sh: $REGAIT not found; build first (BUILD=dir overrides)" >&2; exit 2; }
command -v python3 >/dev/null || { echo "walk.sh: python3 is needed" >&2; exit 2; }

threads=()
[[ -n "${THREADS:-}" ]] && threads=(--threads "$THREADS")

for s in $SEEDS; do
  dir="$RUNS/walk-$s"
  if [[ -z "${REPLAY_ONLY:-}" ]]; then
    mkdir -p "$dir"
    echo "walk.sh: seed $s: evolving for $MINUTES min -> $dir (log: $dir/evolve.log)" >&2
    "$REGAIT" evolve --seed "$s" --minutes "$MINUTES" "${threads[@]}" --out "$dir" \
      >"$dir/evolve.out" 2>"$dir/evolve.log"
  fi
  [[ -f "$dir/best.genome" ]] || { echo "walk.sh: $dir/best.genome missing" >&2; exit 1; }

  "$REGAIT" replay "$dir/best.genome" --json >"$dir/replay-20s.json"
  "$REGAIT" replay "$dir/best.genome" --ticks 7500 --json >"$dir/replay-60s.json"

  # Model copies: the model the run used (summary.json "model"), modified.
  model=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("model") or "models/elvina.json")' \
    "$dir/summary.json")
  mkdir -p "$dir/robust"
  python3 - "$model" "$dir/robust" <<'EOF'
import json, sys
src, out = sys.argv[1], sys.argv[2]
base = json.load(open(src))
def write(name, edit):
    m = json.loads(json.dumps(base))
    edit(m)
    json.dump(m, open(f"{out}/{name}.json", "w"), indent=1)
write("friction-0.8", lambda m: m["world"].__setitem__("friction", m["world"]["friction"] * 0.8))
write("friction-1.2", lambda m: m["world"].__setitem__("friction", m["world"]["friction"] * 1.2))
def heavier(m):
    for b in m["bodies"]:
        b["mass"] *= 1.1
write("mass-1.1", heavier)
EOF
  for v in friction-0.8 friction-1.2 mass-1.1; do
    "$REGAIT" replay "$dir/best.genome" --model "$dir/robust/$v.json" --json >"$dir/robust/$v.replay.json"
  done
done

python3 - "$RUNS" $SEEDS <<'EOF'
import json, sys
runs, seeds = sys.argv[1], sys.argv[2:]
hz = 125.0  # control ticks per second (elvina)
def load(p):
    return json.load(open(p))
head = ("seed", "distance_m", "lateral_m", "slip_m", "steps", "steps/s", "fell(20s)", "fell(60s)",
        "best@tournament", "robust: f0.8 / f1.2 / m1.1 (m, F = fell)", "bar")
rows = []
for s in seeds:
    d = f"{runs}/walk-{s}"
    r20, r60, summ = load(f"{d}/replay-20s.json"), load(f"{d}/replay-60s.json"), load(f"{d}/summary.json")
    secs = max(r20["survived_ticks"], 1) / hz
    rob = []
    for v in ("friction-0.8", "friction-1.2", "mass-1.1"):
        r = load(f"{d}/robust/{v}.replay.json")
        rob.append(f'{r["distance_m"]:.2f}{"F" if r["fell"] else ""}')
    best = summ.get("best", {})
    # issue 2's bar: >= 0.5 m in 20 s, no fall, real steps, lateral < 1/4 and slip < 1/2 of it
    dist = r20["distance_m"]
    bar = (dist >= 0.5 and not r20["fell"] and r20["steps"] > 0 and r20["lateral_m"] < dist / 4
           and r20["slip_m"] < dist / 2)
    rows.append((s, f'{r20["distance_m"]:.3f}', f'{r20["lateral_m"]:.3f}', f'{r20["slip_m"]:.3f}',
                 str(r20["steps"]), f'{r20["steps"] / secs:.2f}', "yes" if r20["fell"] else "no",
                 "yes" if r60["fell"] else "no", str(best.get("tournament", "-")), " / ".join(rob),
                 "meets" if bar else "misses"))
widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
line = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))
print(line(head))
for r in rows:
    print(line(r))
print("steps = foot lift-offs followed by touch-downs (foot-contact changes = 2 x steps);"
      " 20-s replay unless noted; robust = 20-s replays on model copies;\n"
      "bar = issue 2's: >= 0.5 m, no fall, steps, lateral < 1/4 and slip < 1/2 of the distance")
EOF
