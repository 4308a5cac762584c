#!/usr/bin/env bash
# Runs the course's cooperative (two Panda) simulation in Octave and writes the golden
# record (CSV, one row per tick). See tests/data/golden/README.md.
#
#   tools/golden/run_course.sh <course checkout> <out.csv>
#
# GOLDEN_KEEP=<dir> also leaves the adapted copy there (for probing it by hand).
#
# <course checkout>: a tree of paololais/cooperative_robotics, branch `project`. It is
# copied to a scratch directory; only the copy is adapted, and only for Octave:
# - panda.mat holds a Robotics System Toolbox rigidBodyTree: `panda_model()` gives its
#   joint origins instead, and shims/getTransform.m, shims/geometricJacobian.m compute
#   the two toolbox calls the course makes;
# - Task.m's abstract method block becomes a handle `eq` (Octave 7 has neither);
# - the UDP viewer link, the real-time slowdown and the plotting logger are replaced by
#   the shims (the logger records each tick instead).
# No control code is changed.
set -euo pipefail
src=$(realpath "$1")/3_cooperative_manipulation
out=$(realpath -m "$2")
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -r "$src"/. "$work"/
rm -f "$work"/SimulationLogger.m "$work"/UDP_interface.m \
  "$work"/simulation_scripts/SlowdownToRealtime.m
cp "$here"/shims/*.m "$work"/
grep -q 'model = load("panda.mat");' "$work"/main.m
sed -i 's/model = load("panda.mat");/model = panda_model();/' "$work"/main.m
# Octave 7 allows abstract method declarations only in @-folders, and its handle classes
# have no `==`: Task's abstract block (every task class defines the three methods anyway)
# becomes an `eq` by task name (the names in main.m are unique, so it is MATLAB's handle
# identity here).
grep -q 'methods (Abstract)' "$work"/tasks/Task.m
sed -i '/methods (Abstract)/,/end/c\    methods\n        function r = eq(a, b)\n            r = strcmp(a.task_name, b.task_name);\n        end\n    end' "$work"/tasks/Task.m
if [ -n "${GOLDEN_KEEP:-}" ]; then rm -rf "$GOLDEN_KEEP"; cp -r "$work" "$GOLDEN_KEEP"; fi
cd "$work"
GOLDEN_OUT="$out" octave --no-gui --no-window-system --quiet --eval 'main' > "$work"/octave.log 2>&1 \
  || { cat "$work"/octave.log; exit 1; }
grep -E "reached|completed" "$work"/octave.log || true
