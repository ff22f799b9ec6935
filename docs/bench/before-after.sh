#!/bin/bash
# Before/after, interleaved: fleet-bench of two builds, each with its own binaries.
#   docs/bench/before-after.sh BEFORE_BIN_DIR AFTER_BIN_DIR OUT_DIR [PAIRS]
# Each bin dir holds fleet-bench, coordinator, controller, plant-sim and zenoh-pingpong
# (copy `target/release/` of each tree). Writes OUT_DIR/{n1,n100}-{before,after}-K.json.
set -euo pipefail
before=$1 after=$2 out=$3 pairs=${4:-3}
mkdir -p "$out"
for k in $(seq 1 "$pairs"); do
  for side in before after; do
    d=$before; [ "$side" = after ] && d=$after
    "$d/fleet-bench" --bin-dir "$d" --scara 1 --lockstep-duration 2 --realtime-duration 5 \
      --json > "$out/n1-$side-$k.json"
    "$d/fleet-bench" --bin-dir "$d" --scara 100 --batch --telemetry-every 10 \
      --compression lz4 --in-plant --lockstep-duration 1 --realtime-duration 5 \
      --json > "$out/n100-$side-$k.json"
  done
done
