# netns-lib.sh: the network-namespace hosts that netns-fleet.sh and soak.sh run a fleet on,
# sourced by both (not run on its own). Every host of a manifest's [deploy] section becomes a
# network namespace joined to the coordinator's host by a veth link (a star, the
# coordinator's host in the middle); each runs exactly what `coordinator plan MANIFEST
# --host H` prints for it. Needs root (CAP_NET_ADMIN).
#
# Addresses: a host's address A.B.C.D from [deploy.hosts] is put on its end of the link,
# A.B.C.1 on the coordinator host's end; the coordinator host's own address goes on its
# loopback, reached by the other hosts through their link.
#
# After netns_up: hosts (name addr), hub, hub_addr, link_of/gw_of per host, plan_args.
# netns_launch starts every process and fills proc_pid/proc_cmd/proc_ns by process name
# (<host>-<program>, e.g. arms-controller), so a caller can kill and restart one.

netns_bin_dir() { # [DIR]: where plant-sim, controller, coordinator, zenoh-router are
  local here=$1 dir=$2
  if [ -z "$dir" ]; then
    if command -v coordinator >/dev/null; then dir=$(dirname "$(command -v coordinator)")
    elif [ -x "$here/../../target/release/coordinator" ]; then dir=$here/../../target/release
    else dir=$here/../../target/debug; fi
  fi
  (cd "$dir" && pwd)
}

tag="ppc$$"
ns() { echo "${tag}-$1"; }
pids=()
declare -A link_of gw_of proc_pid proc_cmd proc_ns

netns_cleanup() {
  for p in "${pids[@]:-}"; do kill "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]:-}"; do kill -9 "$p" 2>/dev/null || true; done
  for h in "${hosts[@]}"; do ip netns del "$(ns "${h%% *}")" 2>/dev/null || true; done
}

netns_up() { # MANIFEST: hosts and addresses from the plan's headers; namespaces and links
  local manifest=$1 h name addr a b k=0
  mapfile -t hosts < <(coordinator plan "$manifest" | sed -n 's/^# host \([^ ]*\) (\(.*\))$/\1 \2/p')
  [ ${#hosts[@]} -gt 0 ] || { echo "netns: no hosts planned in $manifest" >&2; exit 2; }
  hub=""
  for h in "${hosts[@]}"; do
    name=${h%% *}
    if coordinator plan "$manifest" --host "$name" | grep -q '^coordinator run'; then hub=$name; fi
  done
  trap netns_cleanup EXIT
  hub_addr=""
  for h in "${hosts[@]}"; do
    name=${h%% *}; addr=${h#* }
    ip netns add "$(ns "$name")"
    ip -n "$(ns "$name")" link set lo up
    [ "$name" = "$hub" ] && hub_addr=$addr
  done
  ip -n "$(ns "$hub")" addr add "$hub_addr/32" dev lo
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
}

netns_security() { # MANIFEST OUT HERE TLS ACL: certificates and configs; extends plan_args
  local manifest=$1 out=$2 here=$3 tls=$4 acl=$5 f names=()
  [ "$tls" = 1 ] || return 0
  mkdir -p "$out/security"
  for f in "$here"/../security/*.json5; do
    sed "s#/etc/ppc/certs#$out/certs#g" "$f" > "$out/security/$(basename "$f")"
  done
  plan_args+=(--tls-dir "$out/security")
  if [ "$acl" = 1 ]; then
    # the generated router.json5 replaces the shipped one; the plan names the certificates
    plan_args+=(--acl-out "$out/security" --cert-dir "$out/certs")
    read -r -a names < <(coordinator plan "$manifest" "${plan_args[@]}" 2>&1 >/dev/null \
      | sed -n 's#^ *[^ ]*make-certs\.sh [^ ]* ##p') || true
    [ ${#names[@]} -gt 0 ] || { echo "netns: coordinator plan --acl-out named no certificates" >&2; exit 2; }
  fi
  PPC_CERT_SANS="IP:$hub_addr" "$here/../security/make-certs.sh" "$out/certs" "${names[@]}" >/dev/null
}

netns_start() { # NAME: (re)starts process NAME from proc_cmd/proc_ns, appending to its log
  local name=$1
  ip netns exec "${proc_ns[$name]}" sh -c "cd '$out' && exec ${proc_cmd[$name]}" \
    >> "$out/logs/$name.log" 2>&1 &
  proc_pid[$name]=$!
  pids+=($!)
}

netns_launch() { # MANIFEST [COORDINATOR_EXTRA]: routers first, then the nodes, the coordinator last
  local manifest=$1 extra=${2:-} pass h name line prog key
  for pass in router nodes coordinator; do
    for h in "${hosts[@]}"; do
      name=${h%% *}
      while IFS= read -r line; do
        prog=${line%% *}
        case "$pass:$prog" in
          router:zenoh-router | nodes:plant-sim | nodes:controller) ;;
          coordinator:coordinator) line="$line $extra" ;;
          *) continue ;;
        esac
        key=$name-$prog
        while [ -n "${proc_cmd[$key]:-}" ]; do key=$key+; done
        proc_cmd[$key]=$line; proc_ns[$key]=$(ns "$name")
        netns_start "$key"
        [ "$prog" = coordinator ] && coordinator_name=$key
      done < <(coordinator plan "$manifest" --host "$name" "${plan_args[@]}")
    done
    [ $pass = router ] && sleep 1
  done
  return 0
}

netns_cut() { # HOST SECONDS [LOG]: takes HOST's link down for SECONDS, then restores it
  local host=$1 secs=$2
  ip -n "$(ns "$host")" link set "${link_of[$host]}" down
  sleep "$secs"
  ip -n "$(ns "$host")" link set "${link_of[$host]}" up
  # a link going down takes its routes with it: put the one to the hub back
  ip -n "$(ns "$host")" route replace "$hub_addr/32" via "${gw_of[$host]}"
}
