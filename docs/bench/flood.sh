#!/usr/bin/env bash
# Floods against the shipped secure deployment (deploy/security: mutual TLS over QUIC, the
# default-deny ACL, the router's downsampling and size filter), measured in ONE realtime run,
# phases interleaved: none, 10 000 denied commands/s from a monitor certificate (the ACL
# drops them), 10 000 status queries/s from a monitor (allowed, downsampled by the router),
# and a control with a busy loop using the CPU the flooder used — each ROUNDS times.
# Per phase: the loop's deadline misses and round-trip p99 (from the run's recording, by
# receipt time), the router's and the flooder's CPU (% of one core).
# usage: docs/bench/flood.sh OUT_DIR    env: PHASE_SECS=10 ROUNDS=2 RATE=10000
#        BIN=target/release (or target/debug) MANIFEST=deploy/fleets/demo.toml DT=0.005
# The fleet's laws run in a controller process (controller = "separate"), so the loop
# crosses the router twice a tick; DT sets its period (at 1 kHz that loop misses most deadlines
# through a TLS router on a 2-core machine even without a flood). Prints the Markdown table.
set -euo pipefail
out=${1:?usage: flood.sh OUT_DIR}
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${BIN:-$root/target/release}
phase_secs=${PHASE_SECS:-10}; rounds=${ROUNDS:-2}; rate=${RATE:-10000}; dt=${DT:-0.005}
manifest=${MANIFEST:-$root/deploy/fleets/demo.toml}
rm -rf "$out"; mkdir -p "$out"
"$root/deploy/security/make-certs.sh" "$out/certs" > "$out/make-certs.log" 2>&1
for role in router coordinator plant controller monitor; do
  sed "s|/etc/ppc/certs|$out/certs|g" "$root/deploy/security/$role.json5" > "$out/$role.json5"
done
phases=$(for _ in $(seq 1 "$rounds"); do printf 'none,denied,queries,busy,'; done); phases=${phases%,}
nphases=$((4 * rounds)); lead=10
duration=$((lead + nphases * phase_secs + 5))
fleet=$(sed -n 's/^name = "\(.*\)"/\1/p' "$manifest" | head -1)
robot=$(sed -n 's/^id = "\(.*\)"/\1/p' "$manifest" | head -1)
sed -e "s/^duration = .*/duration = $duration.0/" -e 's/^controller = .*/controller = "separate"/' \
  -e 's/^mode = .*/mode = "realtime"/' -e "s/^dt = .*/dt = $dt/" "$manifest" > "$out/fleet.toml"
port=$((24000 + RANDOM % 2000)); ep=quic/localhost:$port
retry=(--cfg 'connect/timeout_ms:{client: 60000}' --cfg 'connect/retry:{period_init_ms: 100, period_max_ms: 500}')
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
"$bin/zenoh-router" -c "$out/router.json5" -l "quic/127.0.0.1:$port" > "$out/router.log" 2>&1 &
router=$!; pids+=("$router")
sleep 1
for node in plant-sim:plant controller:controller; do
  "$bin/${node%%:*}" --fleet "$fleet" --exit-on-stop -c "$out/${node##*:}.json5" -e "$ep" "${retry[@]}" \
    > "$out/${node%%:*}.log" 2>&1 &
  pids+=("$!")
done
"$bin/coordinator" run "$out/fleet.toml" --no-spawn --no-plots --verdict report --out "$out/run" \
  -c "$out/coordinator.json5" -e "$ep" "${retry[@]}" > "$out/coordinator.out" 2> "$out/coordinator.err" &
coord=$!; pids+=("$coord")
sleep "$lead"
"$bin/flood" send --fleet "$fleet" --robot "$robot" --phases "$phases" --phase-secs "$phase_secs" \
  --rate "$rate" --router-pid "$router" -c "$out/monitor.json5" -e "$ep" > "$out/phases.jsonl" 2> "$out/flood.err"
wait "$coord" || echo "coordinator exit $? (see $out/coordinator.err)" >&2
"$bin/flood" table --phases "$out/phases.jsonl" --run "$out/run" | tee "$out/table.md"
