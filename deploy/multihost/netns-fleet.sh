#!/usr/bin/env bash
# netns-fleet.sh MANIFEST OUT_DIR [--tls|--acl] [--cut HOST AFTER_S FOR_S] [--verdict report] [--bin-dir DIR]
#
# Runs a multi-host fleet on one machine: every host of MANIFEST's [deploy] section becomes
# a network namespace, joined to the coordinator's host by a veth link, and each namespace
# runs exactly what `coordinator plan MANIFEST --host H` prints for it — its Zenoh router,
# its plant-sim and controller, and on the coordinator's host the coordinator
# (netns-lib.sh: the namespaces, links and addresses). Needs root (CAP_NET_ADMIN).
#
#   --tls           mutual TLS + access control: certificates from deploy/security/make-certs.sh
#                   (with the coordinator host's address in their names) into OUT_DIR/certs,
#                   the shipped configs pointed at them in OUT_DIR/security
#   --acl           as --tls, with the least-privilege access control per node that
#                   `coordinator plan --acl-out` generates (router.json5 and one config per
#                   node in OUT_DIR/security; make-certs.sh issues the per-node certificates)
#   --cut H A F     A seconds after the coordinator starts, take H's link down for F seconds
#   --verdict report  the coordinator only prints its verdict (default: it exits 5, and so
#                   does this script, when a robot broke its guarantee)
#   --bin-dir DIR   where plant-sim, controller, coordinator, zenoh-router are (default: PATH,
#                   then target/release, then target/debug)
#
# Logs: OUT_DIR/logs/<host>-<program>.log (cuts.log for --cut). Exit status: the coordinator's.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=netns-lib.sh
. "$here/netns-lib.sh"
manifest=${1:?usage: netns-fleet.sh MANIFEST OUT_DIR [--tls|--acl] [--cut HOST AFTER_S FOR_S] [--verdict report] [--bin-dir DIR]}
out=${2:?usage: netns-fleet.sh MANIFEST OUT_DIR ...}
shift 2
tls=0; acl=0; cut_host=""; cut_after=0; cut_for=0; bin_dir=""; verdict=""
while [ $# -gt 0 ]; do
  case "$1" in
    --tls) tls=1; shift ;;
    --acl) tls=1; acl=1; shift ;;
    --cut) cut_host=$2; cut_after=$3; cut_for=$4; shift 4 ;;
    --bin-dir) bin_dir=$2; shift 2 ;;
    --verdict) verdict="--verdict $2"; shift 2 ;;
    *) echo "netns-fleet.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
bin_dir=$(netns_bin_dir "$here" "$bin_dir")
export PATH="$bin_dir:$PATH"
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
manifest=$(cd "$(dirname "$manifest")" && pwd)/$(basename "$manifest")

netns_up "$manifest"
plan_args=(--one-shot --out "$out")
netns_security "$manifest" "$out" "$here" $tls $acl
netns_launch "$manifest" "$verdict"
coord=${proc_pid[$coordinator_name]}
if [ -n "$cut_host" ]; then
  (
    sleep "$cut_after"
    echo "cut $cut_host at $(date +%s%N)" >> "$out/logs/cuts.log"
    netns_cut "$cut_host" "$cut_for"
    echo "restore $cut_host at $(date +%s%N)" >> "$out/logs/cuts.log"
  ) &
  pids+=($!)
fi
status=0
wait "$coord" || status=$?
echo "coordinator exited with $status; logs in $out/logs" >&2
exit $status
