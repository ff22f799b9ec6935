#!/usr/bin/env bash
# Process memory over a long realtime run: `coordinator run` (recording, default split
# policy) spawns the fleet's nodes; the resident set (VmRSS) of the coordinator and of each
# node it spawned (plant-sim, controller) is sampled every minute. Prints, per process, the
# RSS at minute 1, at the middle and at the last minute, the growth from minute 1, and
# whether it stays within 5 % of minute 1 (the issue's bound). The peer topology has no
# router; docs/bench/flood.sh measures one.
# usage: docs/bench/memory-flat.sh OUT_DIR
#   env: MINUTES=10  MANIFEST=deploy/fleets/demo.toml (run as controller = "separate")
#        BIN=target/release  SAMPLE_SECS=60 (the sampling period; a "minute" below)
set -euo pipefail
out=${1:?usage: memory-flat.sh OUT_DIR}
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${BIN:-$root/target/release}
minutes=${MINUTES:-10}; period=${SAMPLE_SECS:-60}
manifest=${MANIFEST:-$root/deploy/fleets/demo.toml}
rm -rf "$out"; mkdir -p "$out"
duration=$((minutes * period + 5))
sed -e "s/^duration = .*/duration = $duration.0/" -e 's/^controller = .*/controller = "separate"/' \
  -e 's/^mode = .*/mode = "realtime"/' "$manifest" > "$out/fleet.toml"
"$bin/coordinator" run "$out/fleet.toml" --no-plots --verdict report --out "$out/run" \
  > "$out/coordinator.out" 2> "$out/coordinator.err" &
coord=$!
trap 'kill $coord 2>/dev/null || true' EXIT
rss() { awk '/^VmRSS/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
# the resident set's parts: anonymous (heap, stacks) and file-backed (the binary's pages)
parts() { awk '/^RssAnon|^RssFile/ {printf "%s%s", sep, $2; sep="\t"}' "/proc/$1/status" 2>/dev/null || printf '0\t0'; }
name() { cat "/proc/$1/comm" 2>/dev/null || echo gone; }
: > "$out/rss.tsv"   # minute, pid, name, RSS, RssAnon, RssFile (KiB)
for m in $(seq 1 "$minutes"); do
  sleep "$period"
  for p in $coord $(pgrep -P "$coord" || true); do
    printf '%s\t%s\t%s\t%s\t%s\n' "$m" "$p" "$(name "$p")" "$(rss "$p")" "$(parts "$p")" >> "$out/rss.tsv"
  done
done
wait "$coord" || echo "coordinator exit $? (see $out/coordinator.err)" >&2
python3 - "$out/rss.tsv" "$minutes" <<'PY'
import sys, collections
rows = [l.split("\t") for l in open(sys.argv[1]) if l.strip()]
minutes = int(sys.argv[2]); mid = (minutes + 1) // 2
by = collections.defaultdict(dict)
for m, pid, name, kib, *_ in rows:
    by[(name, pid)][int(m)] = int(kib) / 1024
print("| process | minute 1 (MiB) | minute %d (MiB) | minute %d (MiB) | growth | largest growth | within 5 %% |" % (mid, minutes))
print("|---|---|---|---|---|---|---|")
for (name, pid), s in sorted(by.items()):
    first, last = s.get(1), s.get(minutes)
    if not first or not last:
        print(f"| {name} ({pid}) | exited early: {s} |"); continue
    worst = max(v / first - 1 for v in s.values())
    ok = "yes" if worst <= 0.05 else "no"
    print(f"| {name} | {first:.1f} | {s.get(mid, 0):.1f} | {last:.1f} | {100*(last/first-1):+.1f} % | {100*worst:+.1f} % | {ok} |")
PY
