#!/usr/bin/env bash
# The coordinator's memory under bursts of traffic, as a link cut's backlog brings them: the
# soak fleet (deploy/fleets/soak.toml without its [deploy] section: 20 robots, 200 Hz,
# batched, separate controllers) run locally through one zenoh-router, the coordinator
# SIGSTOPped for 2 s every 120 s (its traffic queues meanwhile and arrives at once after).
# Samples VmRSS, RssAnon and RssFile every 10 s; prints the anonymous part's growth from
# minute 1, at the last sample and at worst (the soak's bound: within 5 %).
# usage: docs/bench/memory-bursts.sh OUT_DIR
#   env: SECS=490  BIN=target/release  PORT=17890  WRAP="" (a command prefix for the
#        coordinator: e.g. WRAP="env LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2"
#        on a build without the jemalloc allocator, or "heaptrack -o OUT/ht")
set -euo pipefail
out=${1:?usage: memory-bursts.sh OUT_DIR}
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${BIN:-$root/target/release}; secs=${SECS:-490}; port=${PORT:-17890}
rm -rf "$out"; mkdir -p "$out"
awk '/^\[deploy\]/{skip=1} /^\[references/{skip=0} !skip' "$root/deploy/fleets/soak.toml" \
  | grep -v '_host = ' | sed "s/^duration = .*/duration = $secs.0/" > "$out/fleet.toml"
"$bin/zenoh-router" -l "tcp/127.0.0.1:$port" --no-multicast-scouting > "$out/router.log" 2>&1 &
router=$!
trap 'kill $router 2>/dev/null || true' EXIT
sleep 1
# shellcheck disable=SC2086
${WRAP:-} "$bin/coordinator" run "$out/fleet.toml" --no-plots --verdict report --out "$out/run" \
  -m client -e "tcp/127.0.0.1:$port" --no-multicast-scouting > "$out/coordinator.out" 2> "$out/coordinator.err" &
wrapper=$!
sleep 3
coord=$(for p in $(pgrep -f "coordinator run $out/fleet.toml"); do
  [ "$(cat "/proc/$p/comm" 2>/dev/null)" = coordinator ] && echo "$p"; done | head -1)
: > "$out/rss.tsv"   # seconds, VmRSS, RssAnon, RssFile (KiB)
t=0
while kill -0 "$wrapper" 2>/dev/null; do
  sleep 10; t=$((t + 10))
  parts=$(awk '/^VmRSS|^RssAnon|^RssFile/ {printf "\t%s", $2}' "/proc/$coord/status" 2>/dev/null) || break
  echo "$t$parts" >> "$out/rss.tsv"
  # sampled before the burst: the next sample, 10 s on, is the first after it
  if [ $((t % 120)) -eq 0 ]; then kill -STOP "$coord"; sleep 2; kill -CONT "$coord"; fi
done
python3 - "$out/rss.tsv" <<'PY'
import sys
rows = [[int(x) for x in l.split()] for l in open(sys.argv[1]) if len(l.split()) == 4]
base = next(r for r in rows if r[0] >= 60)
after = [r for r in rows if r[0] >= base[0]]
for name, i in (("VmRSS", 1), ("RssAnon", 2), ("RssFile", 3)):
    g = [r[i] / base[i] - 1 for r in after]
    print(f"{name}: {base[i]} KiB at {base[0]} s, {after[-1][i]} KiB at {after[-1][0]} s "
          f"({100 * g[-1]:+.1f} %), worst {100 * max(g):+.1f} %")
PY
