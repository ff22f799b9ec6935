#!/usr/bin/env bash
# netns-fleet.sh MANIFEST OUT_DIR [--tls|--acl] [--cut HOST AFTER_S FOR_S] [--verdict report] [--bin-dir DIR]
#
# Runs a multi-host fleet on one machine: every host of MANIFEST's [deploy] section becomes
# a network namespace, joined to the coordinator's host by a veth link (a star, the
# coordinator's host in the middle), and each namespace runs exactly what
# `coordinator plan MANIFEST --host H` prints for it — its Zenoh router, its plant-sim and
# controller, and on the coordinator's host the coordinator. Needs root (CAP_NET_ADMIN).
#
# Addresses: a host's address A.B.C.D from [deploy.hosts] is put on its end of the link,
# A.B.C.1 on the coordinator host's end; the coordinator host's own address goes on its
# loopback, reached by the other hosts through their link.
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
# Logs: OUT_DIR/logs/<host>-<process>.log. Exit status: the coordinator's.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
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
if [ -z "$bin_dir" ]; then
  if command -v coordinator >/dev/null; then bin_dir=$(dirname "$(command -v coordinator)")
  elif [ -x "$here/../../target/release/coordinator" ]; then bin_dir=$here/../../target/release
  else bin_dir=$here/../../target/debug; fi
fi
bin_dir=$(cd "$bin_dir" && pwd)
export PATH="$bin_dir:$PATH"
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
manifest=$(cd "$(dirname "$manifest")" && pwd)/$(basename "$manifest")

# hosts and addresses, from the plan's headers; the coordinator's host runs `coordinator run`
mapfile -t hosts < <(coordinator plan "$manifest" | sed -n 's/^# host \([^ ]*\) (\(.*\))$/\1 \2/p')
[ ${#hosts[@]} -gt 0 ] || { echo "netns-fleet.sh: no hosts planned" >&2; exit 2; }
hub=""
for h in "${hosts[@]}"; do
  name=${h%% *}
  if coordinator plan "$manifest" --host "$name" | grep -q '^coordinator run'; then hub=$name; fi
done
tag="ppc$$"
ns() { echo "${tag}-$1"; }
pids=()
cleanup() {
  for p in "${pids[@]:-}"; do kill "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]:-}"; do kill -9 "$p" 2>/dev/null || true; done
  for h in "${hosts[@]}"; do ip netns del "$(ns "${h%% *}")" 2>/dev/null || true; done
}
trap cleanup EXIT

hub_addr=""
for h in "${hosts[@]}"; do
  name=${h%% *}; addr=${h#* }
  ip netns add "$(ns "$name")"
  ip -n "$(ns "$name")" link set lo up
  [ "$name" = "$hub" ] && hub_addr=$addr
done
ip -n "$(ns "$hub")" addr add "$hub_addr/32" dev lo
declare -A link_of gw_of
k=0
for h in "${hosts[@]}"; do
  name=${h%% *}; addr=${h#* }
  [ "$name" = "$hub" ] && continue
  a="v$$h$k"; b="v$$r$k"; k=$((k + 1))
  ip link add "$a" type veth peer name "$b"
  ip link set "$a" netns "$(ns "$hub")"
  ip link set "$b" netns "$(ns "$name")"
  ip -n "$(ns "$hub")" addr add "${addr%.*}.1/24" dev "$a"
  ip -n "$(ns "$name")" addr add "$addr/24" dev "$b"
  ip -n "$(ns "$hub")" link set "$a" up
  ip -n "$(ns "$name")" link set "$b" up
  ip -n "$(ns "$name")" route add "$hub_addr/32" via "${addr%.*}.1"
  link_of[$name]=$b
  gw_of[$name]=${addr%.*}.1
done

plan_args=(--one-shot --out "$out")
if [ $tls = 1 ]; then
  mkdir -p "$out/security"
  for f in "$here"/../security/*.json5; do
    sed "s#/etc/ppc/certs#$out/certs#g" "$f" > "$out/security/$(basename "$f")"
  done
  plan_args+=(--tls-dir "$out/security")
  names=()
  if [ $acl = 1 ]; then
    # the generated router.json5 replaces the shipped one; the plan names the certificates
    plan_args+=(--acl-out "$out/security" --cert-dir "$out/certs")
    read -r -a names < <(coordinator plan "$manifest" "${plan_args[@]}" 2>&1 >/dev/null \
      | sed -n 's#^ *[^ ]*make-certs\.sh [^ ]* ##p') || true
    [ ${#names[@]} -gt 0 ] || { echo "netns-fleet.sh: coordinator plan --acl-out named no certificates" >&2; exit 2; }
  fi
  PPC_CERT_SANS="IP:$hub_addr" "$here/../security/make-certs.sh" "$out/certs" "${names[@]}" >/dev/null
fi

start() { # host, index, command line
  ip netns exec "$(ns "$1")" sh -c "cd '$out' && exec $3" > "$out/logs/$1-$2.log" 2>&1 &
  pids+=($!)
}
# routers first, on every host; then the nodes; the coordinator last
for pass in router nodes coordinator; do
  for h in "${hosts[@]}"; do
    name=${h%% *}; i=0
    while IFS= read -r line; do
      i=$((i + 1))
      case "$pass:$line" in
        router:zenoh-router*) start "$name" "$i-router" "$line" ;;
        nodes:plant-sim*) start "$name" "$i-plant-sim" "$line" ;;
        nodes:controller*) start "$name" "$i-controller" "$line" ;;
        coordinator:coordinator*) start "$name" "$i-coordinator" "$line $verdict"; coord=$! ;;
      esac
    done < <(coordinator plan "$manifest" --host "$name" "${plan_args[@]}")
  done
  [ $pass = router ] && sleep 1
done
if [ -n "$cut_host" ]; then
  (
    sleep "$cut_after"
    echo "cut $cut_host at $(date +%s%N)" >> "$out/logs/cuts.log"
    ip -n "$(ns "$cut_host")" link set "${link_of[$cut_host]}" down
    sleep "$cut_for"
    ip -n "$(ns "$cut_host")" link set "${link_of[$cut_host]}" up
    # a link going down takes its routes with it: put the one to the hub back
    ip -n "$(ns "$cut_host")" route replace "$hub_addr/32" via "${gw_of[$cut_host]}"
    echo "restore $cut_host at $(date +%s%N)" >> "$out/logs/cuts.log"
  ) &
  pids+=($!)
fi
status=0
wait "$coord" || status=$?
echo "coordinator exited with $status; logs in $out/logs" >&2
exit $status
