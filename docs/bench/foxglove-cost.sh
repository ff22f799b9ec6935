#!/usr/bin/env bash
# The cost of the Foxglove view (docs/foxglove.md, "What it costs the loop"): fleet-bench's
# realtime run with four settings, interleaved within each repeat so drifts in the machine's
# load spread over all four:
#   off     --no-3d            no view at all (the coordinator as before the view)
#   rec3d   (default)          the recording's 3D channels only
#   server  --foxglove         + the WebSocket server, no client
#   client  --foxglove-client  + one connected client subscribed to every channel
# for two fleets, REPEATS times each; prints one Markdown row per run, then the medians.
#
#   docs/bench/foxglove-cost.sh            (BIN=target/release REPEATS=3 DUR=10)
#   SUMMARY_ONLY=1 OUT=dir docs/bench/foxglove-cost.sh   (the tables of runs already made)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${BIN:-target/release}
REPEATS=${REPEATS:-3}
DUR=${DUR:-10}
OUT=${OUT:-out/foxglove-cost}
mkdir -p "$OUT"
[ -n "${SUMMARY_ONLY:-}" ] || tests/clients/setup.sh >/dev/null
FLEETS=("--scara 5 --in-plant" "--scara 20 --batch --in-plant")
declare -A CFG=([off]="--no-3d" [rec3d]="" [server]="--foxglove" [client]="--foxglove-client")
for f in "${!FLEETS[@]}"; do
    [ -n "${SUMMARY_ONLY:-}" ] && break
    for r in $(seq "$REPEATS"); do
        for c in off rec3d server client; do
            # shellcheck disable=SC2086
            "$BIN/fleet-bench" ${FLEETS[$f]} ${CFG[$c]} --realtime-duration "$DUR" \
                --lockstep-duration 1 --json >"$OUT/fleet$f-$c-$r.json"
        done
    done
done
python3 - "$OUT" "${FLEETS[@]}" <<'PY'
import glob, json, os, statistics, sys
out, fleets = sys.argv[1], sys.argv[2:]
cfgs = ["off", "rec3d", "server", "client"]
print("| fleet | view | run | misses (share) | worst robot | loop RTT p50 / p99 (µs) | bare Zenoh p50 / p99 (µs) | client msgs |")
print("|---|---|---|---|---|---|---|---|")
med = {}
for f, flags in enumerate(fleets):
    for c in cfgs:
        rows = []
        for p in sorted(glob.glob(os.path.join(out, f"fleet{f}-{c}-*.json"))):
            j = json.load(open(p))
            rows.append(j)
            cl = j.get("foxglove_client") or {}
            print(f"| `{flags}` | {c} | {p.rsplit('-', 1)[1][:-5]} | {j['deadline_miss_share']:.2e} | {j['worst_robot_miss_share']:.2e} "
                  f"| {j['realtime_rtt_p50_us']:.2f} / {j['realtime_rtt_p99_us']:.1f} "
                  f"| {j['bare_zenoh_rtt_p50_us']:.0f} / {j['bare_zenoh_rtt_p99_us']:.0f} | {cl.get('messages', '-')} |")
        med[(f, c)] = rows
print()
print("| fleet | view | median misses | median RTT p50 / p99 (µs) | median bare p50 / p99 (µs) |")
print("|---|---|---|---|---|")
for f, flags in enumerate(fleets):
    for c in cfgs:
        rows = med[(f, c)]
        if not rows:
            continue
        m = lambda k: statistics.median(r[k] for r in rows)
        print(f"| `{flags}` | {c} | {m('deadline_miss_share'):.2e} | {m('realtime_rtt_p50_us'):.2f} / {m('realtime_rtt_p99_us'):.1f} "
              f"| {m('bare_zenoh_rtt_p50_us'):.0f} / {m('bare_zenoh_rtt_p99_us'):.0f} |")
PY
