#!/bin/bash
# Runs a mission on the two hosts of configs/deploy/two_hosts.toml on this one machine,
# each host in its own mount namespace (private tmpfs on /dev/shm and on the iceoryx2
# root), so that only loopback networking joins them. Needs root (unshare --mount).
#
#   tools/xhost/two_hosts.sh OUT_DIR [launch options for both hosts...] [-- base-only options]
#
# e.g. tools/xhost/two_hosts.sh runs/x --mode realtime --no-record -- --inject kill:bridge@6
# Writes OUT_DIR/base (summary.json), OUT_DIR/right (host.json) and each host's stderr.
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
host() {
    local name=$1
    shift
    unshare --mount --propagation private sh -c \
        'mount -t tmpfs tmpfs /dev/shm && mount -t tmpfs tmpfs "$0" && exec "$@"' "$roots" \
        "$tandem" launch "$config" --deploy "$deploy" --host "$name" --run-dir "$out/$name" "$@"
}
host right "${both[@]}" 2>"$out/right.log" &
right=$!
host base "${both[@]}" "${base[@]}" 2>"$out/base.log"
wait $right
