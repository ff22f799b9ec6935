#!/usr/bin/env bash
# The README's demo, realtime, N times in a row, each beside bare Zenoh measured in the same
# minute, and the funnels read back from the recording (coordinator analyze run.mcap).
# usage: docs/bench/demo-realtime.sh N OUT_DIR [--busy]   (--busy: one busy loop beside it)
#   MANIFEST=deploy/fleets/demo-separate.toml docs/bench/demo-realtime.sh ...   another manifest
#   BARE_ARGS="--cpus $(($(nproc)-1)) --loop-priority 60"   bare Zenoh placed as a separate loop is
# Bare Zenoh's pinging thread runs under SCHED_FIFO 80 as the tick thread does; both its miss
# shares are printed: from each ping's send, and from its round's due instant (the plant's rule).
# Prints one Markdown row per run.
set -euo pipefail
n=${1:?usage: demo-realtime.sh N OUT_DIR [--busy]}; out=${2:?usage: demo-realtime.sh N OUT_DIR [--busy]}
busy=${3:-}
bin=$(cd "$(dirname "$0")/../../target/release" && pwd)
mkdir -p "$out"
if [ "$busy" = --busy ]; then (while :; do :; done) & busy_pid=$!; trap 'kill $busy_pid' EXIT; fi
echo "| run | worst robot misses | bare Zenoh misses from send / from due (p50 / p99 µs) | worst \|e_x\|/ρ_x, \|e_v\|/ρ_v (from run.mcap) | safe stops | tick lateness p99 / max (µs) | recorded states / cmds / telemetry per robot, dropped | recorded vs the nodes' published counts | exit |"
echo "|---|---|---|---|---|---|---|---|---|"
for i in $(seq 1 "$n"); do
  port=$((23000 + RANDOM % 2000))
  # shellcheck disable=SC2086
  "$bin/zenoh-pingpong" ${BARE_ARGS:-} --no-multicast-scouting -l tcp/127.0.0.1:$port pong >/dev/null 2>&1 & pong=$!
  sleep 0.3
  # shellcheck disable=SC2086
  bare=$("$bin/zenoh-pingpong" ${BARE_ARGS:-} --no-multicast-scouting -e tcp/127.0.0.1:$port ping --size 100 --count 5000 --interval-us 1000 --tick-priority 80)
  kill $pong; wait $pong 2>/dev/null || true
  rm -rf "$out/run$i"
  set +e
  # shellcheck disable=SC2086
  "$bin/coordinator" run ${MANIFEST:-} --out "$out/run$i" --no-plots > "$out/run$i.out" 2> "$out/run$i.err"
  code=$?
  set -e
  "$bin/coordinator" analyze "$out/run$i/run.mcap" --json > "$out/run$i.analyze.json"
  python3 - "$out/run$i" "$bare" "$code" "$i" <<'PY'
import json, sys
d, bare, code, i = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3], sys.argv[4]
s = json.load(open(d + "/summary.json"))
a = json.load(open(d + ".analyze.json"))
ticks = s["ticks"]
rs = s["robots"]
worst_miss = max(r["deadline_misses"] for r in rs) / ticks
ar = a["robots"] if isinstance(a, dict) and "robots" in a else a
ex = max(r["worst_ex_ratio"] for r in ar); ev = max(r["worst_ev_ratio"] for r in ar)
stops = sum(r["events"].get("safe-stop", 0) for r in rs)
late = max(r["tick_late_p99_us"] or 0 for r in rs); lmax = max(r["tick_late_max_us"] or 0 for r in rs)
ch = s["recording"]["channels"]
def per(kind):
    v = sorted({c["written"] for k, c in ch.items() if k.endswith("/" + kind)})
    return "/".join(str(x) for x in v)
dropped = sum(c["dropped"] for c in ch.values())
c = s["recording"].get("completeness")
if c is None:
    comp = "not checked"
elif not c["missing"] and not c["unreported_robots"]:
    comp = f"all {c['published']}"
else:
    comp = f"{c['written']} of {c['published']}, unreported: {len(c['unreported_robots'])}"
print(f"| {i} | {100*worst_miss:.2f} % | {100*bare['miss_share']:.2f} % / {100*bare.get('miss_share_from_due', float('nan')):.2f} % ({bare['p50_us']:.0f} / {bare['p99_us']:.0f}) | {ex:.4f}, {ev:.4f} | {stops} | {late:.0f} / {lmax:.0f} | {per('state')} / {per('cmd')} / {per('telemetry')}, {dropped} | {comp} | {code} |")
PY
done
