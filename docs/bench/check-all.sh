#!/usr/bin/env bash
# `coordinator check` on every shipped manifest, one line each: the continuous-time verdict
# (feas1/feas2, and the scripted disturbance against d̄ where the report has it), and the
# sampled-data condition (the earliest loss of contraction, the binding stage, dt_max, q_min).
# Usage: docs/bench/check-all.sh [path/to/coordinator]   (default: target/release/coordinator)
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${1:-target/release/coordinator}
printf '| manifest | exit | continuous-time | sampled-data: first loss of contraction | dt_max | q_min |\n|---|---|---|---|---|---|\n'
for f in deploy/fleets/*.toml; do
    set +e
    json=$("$bin" check "$f" --json 2>/dev/null)
    rc=$?
    set -e
    python3 - "$f" "$rc" "$json" <<'PY'
import json, sys
f, rc, doc = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
robots = doc.get("robots", [])
bad = [r["robot"] for r in robots if not r["report"]["feasible"]]
cont = "feasible" if not bad else "INFEASIBLE: " + ", ".join(bad)
axes = [(r["robot"], a) for r in doc["sampled"]["robots"] for a in r["report"]["axes"]]
run_fail = [(rb, a) for rb, a in axes if not a["pass"]]
if run_fail:
    rb, a = min(run_fail, key=lambda x: x[1]["t_contraction_lost"] or 0.0)
    first = f'{rb} {a["stage"]}[{a["axis"]}] at t = {a["t_contraction_lost"]:.2f} s'
    dt_max = f'{a["dt_max"]:.2e} s'
    q_min = f'{a["q_min"]:.4g}'
else:
    first, dt_max, q_min = "holds for the run", "", ""
print(f"| {f.split('/')[-1]} | {rc} | {cont} | {first} | {dt_max} | {q_min} |")
PY
done
