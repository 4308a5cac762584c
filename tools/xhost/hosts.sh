#!/bin/bash
# Runs a mission on every host of a deployment on this one machine, each host in its own
# mount namespace (private tmpfs on /dev/shm and on the iceoryx2 root), so that only
# loopback networking joins them. Needs root (unshare --mount).
#
#   tools/xhost/hosts.sh OUT_DIR [launch options for every host...] [-- plant-host-only options]
#
# e.g. tools/xhost/hosts.sh runs/x --mode realtime --no-record -- --inject kill:bridge@6
# CONFIG and DEPLOY choose the mission and the deployment (default: the cooperative
# mission on configs/deploy/two_hosts.toml; CONFIG=configs/ring3.toml
# DEPLOY=configs/deploy/three_hosts.toml for three). Writes OUT_DIR/<plant's host>
# (summary.json), OUT_DIR/<host> (host.json) for the others, and each host's stderr.
# Exits with the plant's host's code, once every host has ended (a host without the plant
# ends faults.plant_host_timeout_s after the plant's last state at the latest); an
# interrupted script stops every host it started.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tandem=${TANDEM:-$root/target/release/tandem}
config=${CONFIG:-$root/configs/cooperative.toml}
deploy=${DEPLOY:-$root/configs/deploy/two_hosts.toml}
out=$1
shift
both=()
base=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do both+=("$1"); shift; done
[ $# -gt 0 ] && shift
base=("$@")
roots=${TMPDIR:-/tmp}/tandem
rm -rf "$out"
mkdir -p "$out" "$roots"
# The hosts, the plant's first.
mapfile -t hosts < <(python3 -c '
import sys, tomllib
hosts = tomllib.load(open(sys.argv[1], "rb"))["hosts"]
hosts.sort(key=lambda h: "plant" not in h["processes"])
print("\n".join(h["name"] for h in hosts))' "$deploy")
# Run in a subshell, which becomes the host's `tandem launch` (exec): its pid is the
# launch's, for the trap's signal.
host() {
    local name=$1
    shift
    exec unshare --mount --propagation private sh -c \
        'mount -t tmpfs tmpfs /dev/shm && mount -t tmpfs tmpfs "$0" && exec "$@"' "$roots" \
        "$tandem" launch "$config" --deploy "$deploy" --host "$name" --run-dir "$out/$name" "$@"
}
others=()
trap 'kill -TERM "${others[@]}" 2>/dev/null || true' EXIT
for h in "${hosts[@]:1}"; do
    (host "$h" "${both[@]}") 2>"$out/$h.log" &
    others+=($!)
done
code=0
(host "${hosts[0]}" "${both[@]}" "${base[@]}") 2>"$out/${hosts[0]}.log" || code=$?
for p in "${others[@]}"; do wait "$p" || true; done
exit "$code"
