#!/bin/bash
# Two builds of `tandem` side by side, run alternately (docs/BENCHMARKS.md): lockstep
# ticks/s of the cooperative mission, and the real-time run's lateness p99, deadline
# misses and the arms' latency p99. Alternating keeps the machine's load the same for both.
#   tools/bench/ab.sh BEFORE_BIN AFTER_BIN [ROUNDS]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
before=$1
after=$2
rounds=${3:-3}
out=$(mktemp -d)
show() {
    python3 - "$1" "$2" <<'PY'
import json, sys
s = json.load(open(sys.argv[2] + "/summary.json"))
t = s["timing"]
if sys.argv[1] == "lockstep":
    print(f"lockstep {t['ticks_per_s']:.0f} ticks/s, completed {s['completed']}")
else:
    r = t  # the real-time fields are flattened into timing
    lat = [f"{x['p99']:.0f}" for x in r["latency_us"]]
    print(f"realtime lateness p99 {r['lateness_us']['p99']:.0f} us, misses {r['deadline_misses']},"
          f" arm latency p99 {'/'.join(lat)} us, completed {s['completed']}")
PY
}
for i in $(seq "$rounds"); do
    for which in before after; do
        bin=${!which}
        for mode in lockstep realtime; do
            dir=$out/$which-$mode-$i
            "$bin" launch "$root/configs/cooperative.toml" --mode "$mode" --no-record \
                --run-dir "$dir" >/dev/null 2>&1 || true
            echo "round $i $which: $(show $mode "$dir")"
        done
    done
done
