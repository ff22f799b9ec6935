#!/bin/bash
# Before/after, interleaved: fleet-bench of two builds, each with its own binaries, case by
# case (each run measures bare Zenoh first, in the same minute).
#   docs/bench/before-after.sh BEFORE_BIN_DIR AFTER_BIN_DIR OUT_DIR [ROUNDS] [CASES]
# Each bin dir holds fleet-bench, coordinator, controller, plant-sim and zenoh-pingpong
# (copy `target/release/` of each tree). CASES (default all, space-separated):
#   n1     --scara 1, separate
#   n5     --scara 3 --omni 2, separate, one message per robot
#   n5b    the same, batched
#   n100b  --scara 100 --batch --telemetry-every 10 --compression lz4, separate
#   n100ip the same, --in-plant
# Separate cases run with --hops. Writes OUT_DIR/CASE-{before,after}-K.json;
# docs/bench/before-after-table.py OUT_DIR prints them side by side.
# Extra fleet-bench flags for the after side only: AFTER_FLAGS="--loop-priority 60" ...
set -euo pipefail
before=$1 after=$2 out=$3 rounds=${4:-3}
cases=${5:-"n1 n5 n5b n100b n100ip"}
mkdir -p "$out"
case_args() {
  case $1 in
    n1) echo "--scara 1 --hops --lockstep-duration 0.5" ;;
    n5) echo "--scara 3 --omni 2 --hops --lockstep-duration 0.5" ;;
    n5b) echo "--scara 3 --omni 2 --batch --hops --lockstep-duration 0.5" ;;
    n100b) echo "--scara 100 --batch --telemetry-every 10 --compression lz4 --hops --lockstep-duration 0.5" ;;
    n100ip) echo "--scara 100 --batch --telemetry-every 10 --compression lz4 --in-plant --lockstep-duration 0.5" ;;
    *) echo "before-after.sh: unknown case $1" >&2; exit 2 ;;
  esac
}
for k in $(seq 1 "$rounds"); do
  for c in $cases; do
    for side in before after; do
      d=$before extra=${BEFORE_FLAGS:-}
      [ "$side" = after ] && d=$after extra=${AFTER_FLAGS:-}
      # shellcheck disable=SC2046
      "$d/fleet-bench" --bin-dir "$d" $(case_args "$c") $extra --realtime-duration 5 \
        --json > "$out/$c-$side-$k.json" || echo "$c $side $k: fleet-bench exit $?" >&2
    done
  done
done
