#!/bin/bash
# Eight `tandem record`s at once beside a real-time cooperative run made with room for
# OBSERVERS observers (docs/BENCHMARKS.md, "Observers").
#
#   tools/bench/observers.sh OUT_DIR [OBSERVERS]   (default 8)
#
# Prints each recorder's file size and last words, and the run's end.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
t=${TANDEM:-$root/target/release/tandem}
d=$1
obs=${2:-8}
rm -rf "$d"
"$t" launch "$root/configs/cooperative.toml" --mode realtime --run-dir "$d" \
    --observers "$obs" >/dev/null 2>"$d.log" &
sup=$!
while [ ! -f "$d/run.json" ]; do sleep 0.1; done
sleep 1
for i in $(seq 1 8); do "$t" record "$d" --out "$d/obs-$i.mcap" >/dev/null 2>"$d/obs-$i.err" & done
wait $sup
echo "launch exit $?"
wait
for i in $(seq 1 8); do
    echo "recorder $i: $(stat -c %s "$d/obs-$i.mcap" 2>/dev/null || echo none) B; $(tail -n 1 "$d/obs-$i.err" | cut -c1-120)"
done
tail -n 1 "$d.log"
