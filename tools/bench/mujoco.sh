#!/bin/bash
# The MuJoCo plant's real-time figures (docs/BENCHMARKS.md, "The MuJoCo plant"): RUNS
# real-time launches of configs/cooperative_mujoco.toml fault-free and RUNS with the right
# controller killed mid-transport (5 s), each row: deadline misses, lateness p99, the arms'
# state-to-command latency p99, the internal force max and p99 on the object, and (killed)
# the force while the arms were held.
#   tools/bench/mujoco.sh [BIN] [RUNS]     (BIN: a `tandem` built with --features mujoco)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-$root/target/release/tandem}
runs=${2:-5}
out=$(mktemp -d)
row() {
    python3 - "$1" "$2" <<'PY'
import json, sys
s = json.load(open(sys.argv[2] + "/summary.json"))
t, f = s["timing"], s.get("grasp_force") or {}
lat = "/".join(f"{x['p99']:.0f}" for x in t["latency_us"])
held = [x.get("max_internal_force_n") for x in s["faults"]]
held = f"{held[0]:.2f}" if held and held[0] is not None else "-"
print(f"| {sys.argv[1]} | {s['completed']} | {t['deadline_misses']} / {s['ticks']}"
      f" | {t['lateness_us']['p99']:.0f} | {lat} | {f.get('max_internal_n', float('nan')):.2f}"
      f" | {f.get('p99_internal_n', float('nan')):.2f} | {held} |")
PY
}
echo "| run | completed | misses / ticks | lateness p99 (us) | latency p99 left/right (us) | force max (N) | force p99 (N) | force while held (N) |"
echo "|---|---|---|---|---|---|---|---|"
for kind in fault-free killed; do
    for i in $(seq "$runs"); do
        dir=$out/$kind-$i
        extra=()
        [ "$kind" = killed ] && extra=(--inject kill:controller.right@5.0)
        "$bin" launch "$root/configs/cooperative_mujoco.toml" --mode realtime --no-record \
            --run-dir "$dir" "${extra[@]}" >/dev/null 2>&1 || true
        row "$kind $i" "$dir"
    done
done
rm -rf "$out"
