#!/bin/bash
# How the stack's cost grows with the robots and the hosts (docs/BENCHMARKS.md, issue 26).
#
#   tools/bench/scale.sh OUT_DIR [robots|hosts|all]
#
# robots: the cooperative mission (2 arms) and the ring missions of 4, 8 and 16 arms, each
#   `tandem sim` (wall time), lockstep (ticks/s, recorded) and real time at 1 kHz
#   (unrecorded: misses, each arm's p99 state-to-command, held ticks, grasp stress), with
#   the peak RSS per process kind, the run's /dev/shm at its largest (`--bus shared`, so
#   that `du` sees it) and the recording's bytes per plant tick.
# hosts: ring3 on 1, 2 and 3 hosts and ring4 on 5 (one arm per host), lockstep ticks/s and
#   real time (each arm's p99, held ticks, grasp stress), with tools/xhost/hosts.sh
#   (root: unshare). One line of JSON per run on stdout; the runs stay in OUT_DIR.
# ROBOTS="2 8" chooses the robot counts; OBSERVERS=N passes --observers N to every launch.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tandem=${TANDEM:-$root/target/release/tandem}
out=$1
what=${2:-all}
mkdir -p "$out"

# The summary's numbers of one run, as one line of JSON.
report() {
    python3 - "$@" <<'PY'
import json, os, sys
label, summary, shm, mcap = sys.argv[1:5]
s = json.load(open(summary))
t = s["timing"]
line = {"run": label, "completed": s["completed"], "ticks": s["ticks"],
        "ticks_per_s": round(t["ticks_per_s"]),
        "grasp_stress_mm": round(s["grasp_stress"]["max_position_m"] * 1e3, 4)}
rt = t if "latency_us" in t else None
if rt:
    line["misses"] = rt["deadline_misses"]
    line["p99_us_max"] = round(max(r["p99"] for r in rt["latency_us"]))
    line["held_ticks_max"] = max(r["held_ticks"] for r in rt["latency_us"])
kinds = {}
for p in s["processes"]:
    k = str(p["name"]).split(".")[0]
    kinds[k] = max(kinds.get(k, 0), round(p["peak_rss_kib"] / 1024, 1))
line["peak_rss_mib"] = kinds
if shm != "-":
    line["shm_mb"] = round(int(shm) / 1e6, 1)
if mcap != "-" and os.path.exists(mcap):
    line["record_bytes_per_tick"] = round(os.path.getsize(mcap) / (s["ticks"] + 1))
print(json.dumps(line))
PY
}

# `tandem launch` on one host, sampling the run's /dev/shm while it runs.
launch() {
    local label=$1 config=$2
    shift 2
    local dir=$out/$label
    rm -rf "$dir"
    "$tandem" launch "$config" --run-dir "$dir" --bus shared ${OBSERVERS:+--observers $OBSERVERS} \
        "$@" >/dev/null 2>"$dir.log" &
    local pid=$! most=0
    while kill -0 $pid 2>/dev/null; do
        local now
        now=$(du -cb /dev/shm/tdm${pid}x* 2>/dev/null | tail -n 1 | cut -f1 || true)
        [ "${now:-0}" -gt "$most" ] && most=$now
        sleep 0.2
    done
    wait $pid || true
    report "$label" "$dir/summary.json" "$most" "$dir/run.mcap"
}

robots() {
    for n in ${ROBOTS:-2 4 8 16}; do
        local config=$root/configs/ring$n.toml
        [ "$n" = 2 ] && config=$root/configs/cooperative.toml
        local t0 t1
        t0=$(date +%s.%N)
        "$tandem" sim "$config" >/dev/null
        t1=$(date +%s.%N)
        echo "{\"run\": \"sim-$n\", \"wall_s\": $(echo "$t1 - $t0" | bc)}"
        launch "lockstep-$n" "$config"
        launch "realtime-$n" "$config" --mode realtime --no-record
    done
}

# ring3 or ring4 on `hosts` hosts: base has the plant, the coordinator and the logger;
# the arms go round the hosts (with 5 hosts every arm has its own).
deployment() {
    local arms=$1 hosts=$2 file=$3
    python3 - "$arms" "$hosts" > "$file" <<'PY'
import sys
arms, hosts = int(sys.argv[1]), int(sys.argv[2])
on = [["plant", "coordinator", "logger"]] + [[] for _ in range(hosts - 1)]
for a in range(arms):
    on[a + 1 if hosts > arms else a % hosts].append(f"controller.arm{a}")
print(f'[deploy]\nname = "scale{hosts}"')
for i, p in enumerate(on):
    name = "base" if i == 0 else f"host{i}"
    print(f'\n[[hosts]]\nname = "{name}"\nprocesses = {p!r}'.replace("'", '"'))
    print(f'listen = ["tcp/127.0.0.1:{7600 + i}"]')
    if i:
        print('connect = ["tcp/127.0.0.1:7600"]')
PY
}

hosts() {
    for h in 1 2 3 5; do
        local arms=3
        [ "$h" = 5 ] && arms=4
        local config=$root/configs/ring$arms.toml
        if [ "$h" = 1 ]; then
            launch "hosts-1-lockstep" "$config" --no-record
            launch "hosts-1-realtime" "$config" --mode realtime --no-record
            continue
        fi
        deployment $arms $h "$out/deploy$h.toml"
        for mode in lockstep realtime; do
            CONFIG=$config DEPLOY=$out/deploy$h.toml "$root/tools/xhost/hosts.sh" \
                "$out/hosts-$h-$mode" --mode $mode --no-record || true
            report "hosts-$h-$mode" "$out/hosts-$h-$mode/base/summary.json" - -
        done
    done
}

case $what in
    robots) robots ;;
    hosts) hosts ;;
    *) robots; hosts ;;
esac
