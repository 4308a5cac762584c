#!/bin/bash
# Across hosts against one host (docs/BENCHMARKS.md, "Across hosts"): lockstep ticks/s of
# the cooperative mission, and the bridge's one-way hop (p50/p99) in real time.
#   tools/xhost/bench.sh [RUNS]      (root: the hosts run in mount namespaces)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tandem=$root/target/release/tandem
runs=${1:-3}
out=$(mktemp -d)
rate() { python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['timing']['ticks_per_s']))" "$1"; }
echo "lockstep ticks/s, cooperative, --no-record"
for i in $(seq "$runs"); do
    "$tandem" launch "$root/configs/cooperative.toml" --no-record --run-dir "$out/one$i" 2>/dev/null
    "$root/tools/xhost/hosts.sh" "$out/two$i" --no-record
    echo "run $i: one host $(rate "$out/one$i/summary.json"), two hosts $(rate "$out/two$i/base/summary.json")"
done
echo "real time, two hosts, recorded: bridge hop p50/p99 (us) per stream, arm latency p50/p99 (us)"
# CPU of each host's bridge: its threads' utime + stime (clock ticks) from /proc over 4 s.
bridge_ticks() {
    for p in $(pgrep -f "^$tandem bridge"); do
        host=$(tr '\0' ' ' <"/proc/$p/cmdline" | grep -o 'host [a-z]*' | cut -d' ' -f2)
        # Thread names may hold spaces: fields counted after the name's ")".
        echo "$host $(cat /proc/"$p"/task/*/stat 2>/dev/null | sed 's/.*) //' | awk '{s += $12 + $13} END {print s}')"
    done | sort
}
for i in $(seq "$runs"); do
    "$root/tools/xhost/hosts.sh" "$out/rt$i" --mode realtime &
    sleep 4
    bridge_ticks >"$out/cpu0"
    sleep 4
    bridge_ticks >"$out/cpu1"
    wait
    hz=$(getconf CLK_TCK)
    join "$out/cpu0" "$out/cpu1" | awk -v hz="$hz" '{printf "bridge %s %.0f %% of a core; ", $1, ($3 - $2) * 100 / hz / 4}'
    python3 - "$out/rt$i" <<'PY'
import json, sys
d = sys.argv[1]
b = json.load(open(d + "/base/summary.json"))
h = json.load(open(d + "/right/host.json"))
hops = [f"{s['stream']} {s['p50_us']:.0f}/{s['p99_us']:.0f}" for r in (b, h) for s in r["bridge"]["streams"]]
arms = [f"{r['robot']} {r['p50']:.0f}/{r['p99']:.0f}" for r in b["timing"]["latency_us"]]
stress = b["grasp_stress"]["max_position_m"] * 1e3
print(f"completed {b['completed']}, stress {stress:.3f} mm, held {b['timing']['latency_us'][0]['held_ticks']}; hops: {', '.join(hops)}; arms: {', '.join(arms)}")
PY
done
rm -rf "$out"
