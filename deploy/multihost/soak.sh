#!/usr/bin/env bash
# soak.sh MANIFEST OUT_DIR [--minutes M] [--tls|--acl] [--bin-dir DIR]
#
# The endurance run (docs/soak.md): MANIFEST's fleet (deploy/fleets/soak.toml: 20 robots,
# realtime at 200 Hz, batched, separate controllers) over network-namespace hosts
# (netns-lib.sh, as netns-fleet.sh runs it) for M minutes (default 30) under a fault schedule,
# then `coordinator soak-report OUT_DIR`. Needs root (CAP_NET_ADMIN). The schedule (seconds
# from the start; environment overrides):
#   CONTROLLER_EVERY=180 CONTROLLER_DOWN=1
#                         SIGKILL a controller process and start it again CONTROLLER_DOWN s
#                         later (a supervisor's restart delay; the hosts' controllers in
#                         turn). A restart within the watchdog's ticks (about 0.1 s here)
#                         bridges the gap with the held command and no safe stop at all.
#   CUT_EVERY=300 CUT_FIRST=330 CUT_SECS=2
#                         take a host's link to the coordinator's host down for CUT_SECS
#                         (the non-hub hosts in turn, the first host of the plan first)
#   COORDINATOR_AT=1005   SIGKILL the coordinator once and start it again (it attaches to the
#                         run in progress and records into run-2/; 0: never)
#   GARBAGE_RATE=200      mutated messages a second on every robot's loop keys, the batch
#                         keys and events, from a session on the coordinator's host, throughout
#   SAMPLE_SECS=60        the resident memory of every process is sampled this often
#   FIRST_FAULT=60        no fault before this (the funnels' transient)
#
# Writes OUT_DIR/fleet.toml (the manifest with the run's duration), faults.jsonl (one line
# per fault: kind, host, start_unix_ns, end_unix_ns), rss.tsv (sample, name, pid, and
# VmRSS, RssAnon, RssFile in KiB), run-1/ and run-2/ (the coordinators' recordings), logs/<host>-<program>.log, and
# report.md / report.json. Exit status: soak-report's (0: the consistency check passed).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=netns-lib.sh
. "$here/netns-lib.sh"
usage="usage: soak.sh MANIFEST OUT_DIR [--minutes M] [--tls|--acl] [--bin-dir DIR]"
manifest=${1:?$usage}
out=${2:?$usage}
shift 2
minutes=30; tls=0; acl=0; bin_dir=""
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes=$2; shift 2 ;;
    --tls) tls=1; shift ;;
    --acl) tls=1; acl=1; shift ;;
    --bin-dir) bin_dir=$2; shift 2 ;;
    *) echo "soak.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
controller_every=${CONTROLLER_EVERY:-180}; controller_down=${CONTROLLER_DOWN:-1}
cut_every=${CUT_EVERY:-300}; cut_first=${CUT_FIRST:-330}; cut_secs=${CUT_SECS:-2}
coordinator_at=${COORDINATOR_AT:-1005}
garbage_rate=${GARBAGE_RATE:-200}
sample_secs=${SAMPLE_SECS:-60}
first_fault=${FIRST_FAULT:-60}
bin_dir=$(netns_bin_dir "$here" "$bin_dir")
export PATH="$bin_dir:$PATH"
rm -rf "$out"; mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
duration=$((minutes * 60))
sed -e "s/^duration = .*/duration = $duration.0/" "$manifest" > "$out/fleet.toml"
manifest=$out/fleet.toml
fleet=$(sed -n 's/^name = "\(.*\)"/\1/p' "$manifest" | head -1)
robots=$(sed -n 's/^id = "\(.*\)"/\1/p' "$manifest" | paste -sd, -)

netns_up "$manifest"
plan_args=(--one-shot --out "$out/run-1")
netns_security "$manifest" "$out" "$here" $tls $acl
netns_launch "$manifest" "--verdict report"
mapfile -t controllers < <(printf '%s\n' "${!proc_cmd[@]}" | grep -- '-controller' | sort)
mapfile -t cut_hosts < <(for h in "${hosts[@]}"; do [ "${h%% *}" = "$hub" ] || echo "${h%% *}"; done)

# the garbage publisher: a client of the coordinator host's router; under --tls/--acl it
# holds the monitor's certificate, so the router's access control refuses its puts on the
# loop keys (the decoders' part is then the hostile test's, docs/reliability-security.md)
garbage=$hub-garbage
if [ $tls = 1 ]; then
  garbage_session="-c $out/security/monitor.json5 -e quic/localhost:7447"
else
  garbage_session="-m client -e tcp/127.0.0.1:7447 --no-multicast-scouting"
fi
proc_ns[$garbage]=$(ns "$hub")
proc_cmd[$garbage]="flood send --fleet $fleet --robot ${robots%%,*} --garbage-robots $robots \
--phases garbage --phase-secs $((duration + 120)) --rate $garbage_rate $garbage_session"
netns_start "$garbage"

now_ns() { date +%s%N; }
fault() { # KIND HOST START_NS END_NS
  printf '{"kind": "%s", "host": "%s", "start_unix_ns": %s, "end_unix_ns": %s}\n' \
    "$1" "$2" "$3" "$4" >> "$out/faults.jsonl"
}
restart() { # NAME [DOWN_S]: SIGKILL, reap, start again DOWN_S later; sets killed_ns, started_ns
  local pid=${proc_pid[$1]}
  killed_ns=$(now_ns)
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  sleep "${2:-0}"
  started_ns=$(now_ns)
  netns_start "$1"
}
sample_rss() { # SAMPLE: every process's VmRSS, RssAnon and RssFile
  local name kib
  for name in $(printf '%s\n' "${!proc_pid[@]}" | sort); do
    kib=$(awk '/^VmRSS|^RssAnon|^RssFile/ {printf "%s%s", sep, $2; sep="\t"}' \
      "/proc/${proc_pid[$name]}/status" 2>/dev/null || true)
    [ -n "$kib" ] && printf '%s\t%s\t%s\t%s\n' "$1" "$name" "${proc_pid[$name]}" "$kib" >> "$out/rss.tsv"
  done
  return 0
}

: > "$out/faults.jsonl"; : > "$out/rss.tsv"
start_s=$(date +%s)
next_ctl=$controller_every; next_cut=$cut_first; next_rss=$sample_secs
n_ctl=0; n_cut=0; sample=1
[ "$next_ctl" -ge "$first_fault" ] || next_ctl=$first_fault
while kill -0 "${proc_pid[$coordinator_name]}" 2>/dev/null; do
  sleep 1
  el=$(( $(date +%s) - start_s ))
  [ $el -lt $((duration - 20)) ] || continue   # no fault in the run's last 20 s
  if [ ${#controllers[@]} -gt 0 ] && [ $el -ge "$next_ctl" ]; then
    name=${controllers[$((n_ctl % ${#controllers[@]}))]}
    restart "$name" "$controller_down"
    fault controller-kill "${name%-controller*}" "$killed_ns" "$started_ns"
    n_ctl=$((n_ctl + 1)); next_ctl=$((next_ctl + controller_every))
  fi
  if [ ${#cut_hosts[@]} -gt 0 ] && [ $el -ge "$next_cut" ]; then
    h=${cut_hosts[$((n_cut % ${#cut_hosts[@]}))]}
    ( t0=$(now_ns); netns_cut "$h" "$cut_secs"; fault link-cut "$h" "$t0" "$(now_ns)" ) &
    n_cut=$((n_cut + 1)); next_cut=$((next_cut + cut_every))
  fi
  if [ "$coordinator_at" -gt 0 ] && [ $el -ge "$coordinator_at" ]; then
    proc_cmd[$coordinator_name]=${proc_cmd[$coordinator_name]/--out $out\/run-1/--out $out/run-2}
    restart "$coordinator_name"
    fault coordinator-restart "$hub" "$killed_ns" "$started_ns"
    coordinator_at=0
  fi
  if [ $el -ge "$next_rss" ]; then
    sample_rss $sample
    sample=$((sample + 1)); next_rss=$((next_rss + sample_secs))
  fi
done
wait "${proc_pid[$coordinator_name]}" || echo "soak.sh: the coordinator exited with $?" >&2
wait_cuts=$(jobs -p); [ -z "$wait_cuts" ] || sleep $((cut_secs + 1))
# the nodes exit on the run's Stop; give them a moment to write their totals
sleep 2
status=0
coordinator soak-report "$out" --json "$out/report.json" > "$out/report.md" || status=$?
cat "$out/report.md"
exit $status
