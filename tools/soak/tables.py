#!/usr/bin/env python3
"""Markdown tables of a `tandem soak` report: the summary column and the per-fault table
of docs/RELIABILITY.md.

    python3 tools/soak/tables.py runs/soak-1/soak.json
"""
import json
import statistics
import sys


def per_fault(report):
    rows = {}
    for f in report["faults"]:
        rows.setdefault((f["kind"], f["target"]), []).append(f)
    order = ["plant", "controller.left", "controller.right", "coordinator", "logger"]
    out = [
        "| fault | n | detected after (ticks, worst) | held after (ticks, worst) "
        "| back in (ms, min / median / max) | grasp stress (mm, worst) | completed |",
        "|---|---|---|---|---|---|---|",
    ]
    for kind in ["kill", "stop"]:
        for target in order:
            fs = rows.get((kind, target))
            if not fs:
                continue
            det = [f["ticks_until_detected"] for f in fs if f["ticks_until_detected"] is not None]
            missed = len(fs) - len(det)
            detected = (str(max(det)) if det else "") + (f" ({missed} not detected)" if missed else "")
            held = [f["ticks_until_held"] for f in fs if f["ticks_until_held"] is not None]
            unaffected = len(fs) - len(held)
            if not held:
                held_text = "none affected"
            else:
                held_text = str(max(held)) + (f" ({unaffected}: none affected)" if unaffected else "")
            back = sorted(f["restart_ms"] for f in fs if f["restart_ms"] is not None)
            back_text = (
                f"{back[0]:.0f} / {statistics.median(back):.0f} / {back[-1]:.0f}" if back else "-"
            )
            stress = max(f["max_grasp_stress_m"] for f in fs) * 1e3
            done = sum(1 for f in fs if f["mission_completed"])
            out.append(
                f"| {kind} {target} | {len(fs)} | {detected} | {held_text} | {back_text} "
                f"| {stress:.4f} | {done}/{len(fs)} |"
            )
    return "\n".join(out)


def summary(report):
    r = report
    lines = [
        f"launches: {r['runs']}",
        f"faults: {r['faults_injected']} ({r['kills']} kills, {r['stops']} stops)",
        f"detected: {r['detected']}, recovered: {r['recovered']}",
        f"worst held after: {r['worst_ticks_until_held']} ticks",
        f"worst back in: {r['worst_restart_ms']:.0f} ms",
        f"worst grasp stress: {r['worst_grasp_stress_m'] * 1e3:.4f} mm",
        f"missions completed: {r['missions_completed']} / {r['runs']}",
        f"equal to sim: {r['runs_equal_to_simulation']}",
        f"recorded ticks lost: {r['ticks_recorded_lost']} of {r['ticks_total']}",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    report = json.load(open(sys.argv[1]))
    print(summary(report))
    print()
    print(per_fault(report))
