#!/usr/bin/env python3
"""Turns run_course.sh's full record into the committed golden file.

    tools/golden/compact.py <full.csv> <out.csv>

One row per tick k from 0 through the first tick of the course's stop phase:
`tick, phase, ql1..ql7, qr1..qr7`, the joints being the state tick k observes (the
course logs them after the tick's integration, i.e. as tick k + 1's state). Full
precision (repr), so the test can check agreement far below 1e-6 rad.
"""
import csv
import sys

Q0 = [0.0167305, -0.762614, -0.0207622, -2.34352, -0.0305686, 1.53975, 0.753872]

rows = list(csv.DictReader(open(sys.argv[1])))
end = next(k for k, r in enumerate(rows) if r["phase"] == "3")
with open(sys.argv[2], "w") as out:
    out.write("tick,phase," + ",".join(f"ql{i}" for i in range(1, 8)) + ","
              + ",".join(f"qr{i}" for i in range(1, 8)) + "\n")
    for k in range(end + 1):
        if k == 0:
            q = Q0 + Q0
        else:
            r = rows[k - 1]
            q = [float(r[f"ql{i}"]) for i in range(1, 8)] + [float(r[f"qr{i}"]) for i in range(1, 8)]
        out.write(f"{k},{rows[k]['phase']}," + ",".join(repr(v) for v in q) + "\n")
