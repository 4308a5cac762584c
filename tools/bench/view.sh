#!/bin/bash
# The live view's cost (docs/BENCHMARKS.md, "The live view"): real-time cooperative runs,
# alternately without and with `--view` and a client subscribed to every channel
# (examples/view_client.rs). Per run: deadline misses, lateness p99, the arms' latency p99;
# with the view also its CPU (share of one core), the rate per channel and the state's age
# on arrival at the client (publish stamp to the WebSocket frame, one host's clock).
#   tools/bench/view.sh [ROUNDS]
# With BEFORE=path/to/an/older/tandem, each round also runs the view of that binary just
# before this one's, so that a change is compared alternated, in one session.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
rounds=${1:-3}
cd "$root"
cargo build --release --bin tandem --example view_client >/dev/null 2>&1
bin=$root/target/release/tandem
client=$root/target/release/examples/view_client
out=$(mktemp -d)
port=18765
show() {
    python3 - "$1" <<'PY'
import json, sys
t = json.load(open(sys.argv[1] + "/summary.json"))["timing"]
lat = "/".join(f"{x['p99']:.0f}" for x in t["latency_us"])
print(f"misses {t['deadline_misses']}, lateness p99 {t['lateness_us']['p99']:.0f} us, arm latency p99 {lat} us")
PY
}
with_view() { # BIN LABEL ROUND
    local dir=$out/$2-$3
    "$1" launch configs/cooperative.toml --mode realtime --no-record --run-dir "$dir" \
        --view 127.0.0.1:$port >/dev/null 2>&1 &
    local launch=$!
    sleep 2
    local pid
    pid=$(pgrep -f " view $dir" | head -1)
    "$client" $port 8 "$pid" > "$dir.client.json"
    wait $launch
    echo "round $3 $2: $(show "$dir"); client: $(python3 -c "
import json; c = json.load(open('$dir.client.json'))
r = c['rates_hz']; a = c['state_age_ms']
print(f\"view cpu {100 * c['view_cpu_of_a_core']:.1f}% of a core, /plant/state {r.get('/plant/state', 0):.0f} Hz,\"
      f\" /tf {r.get('/tf', 0):.0f} Hz, state age p50 {a['p50']:.2f} p99 {a['p99']:.2f} max {a['max']:.2f} ms\")")"
}
for i in $(seq "$rounds"); do
    dir=$out/without-$i
    "$bin" launch configs/cooperative.toml --mode realtime --no-record --run-dir "$dir" >/dev/null 2>&1
    echo "round $i without: $(show "$dir")"
    if [ -n "${BEFORE:-}" ]; then with_view "$BEFORE" with-before "$i"; fi
    with_view "$bin" with "$i"
done
