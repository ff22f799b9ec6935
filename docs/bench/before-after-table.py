#!/usr/bin/env python3
"""Prints the runs of docs/bench/before-after.sh OUT_DIR as one Markdown table: per case and
side, each round's worst-robot miss share against bare Zenoh's (from due, the plant's rule,
and from send), the loop's round trip p50/p99 against bare Zenoh's p50, and the tick's
wake-up lateness p99. Standard library only."""
import json
import pathlib
import re
import sys

out = pathlib.Path(sys.argv[1])
rows = {}
for f in sorted(out.glob("*-*-*.json")):
    m = re.fullmatch(r"(\w+)-(before|after)-(\d+)\.json", f.name)
    if not m:
        continue
    try:
        j = json.loads(f.read_text())
    except json.JSONDecodeError:
        j = None
    rows.setdefault((m[1], m[2]), []).append((int(m[3]), j))

print("| case | side | round | worst robot | bare from due / from send | "
      "rtt p50 / p99 µs | bare p50 µs | tick late p99 µs | recorded = published |")
print("|---|---|---|---|---|---|---|---|---|")
for (case, side), runs in sorted(rows.items(), key=lambda kv: (kv[0][0], kv[0][1] != "before")):
    for k, j in sorted(runs, key=lambda r: r[0]):
        if j is None:
            print(f"| {case} | {side} | {k} | run failed | | | | | |")
            continue
        c = (j.get("realtime_mcap") or {}).get("completeness") or {}
        same = "yes" if c and c.get("published") == c.get("written") else f"{c.get('written')} of {c.get('published')}"
        due = j.get("bare_zenoh_miss_share_from_due")
        due_s = "-" if due is None else f"{100 * due:.2f} %"
        print(f"| {case} | {side} | {k} | {100 * j['worst_robot_miss_share']:.2f} % | "
              f"{due_s} / {100 * j['bare_zenoh_miss_share']:.2f} % | "
              f"{j['realtime_rtt_p50_us']:.0f} / {j['realtime_rtt_p99_us']:.0f} | "
              f"{j['bare_zenoh_rtt_p50_us']:.0f} | {j['tick_late_p99_us']:.0f} | {same} |")
