#!/bin/bash
# The Panda scenarios against motor inertia (armature) and the control period
# (docs/models.md, "Motor inertia"):
#   docs/bench/panda-armature-sweep.sh [BIN_DIR] [OUT_DIR] ["DTS"] ["ARMATURES"] ["SCENARIOS"]
# BIN_DIR holds coordinator, controller, plant-sim and examples/discrete_gain
# (cargo build --release --bins && cargo build --release -p ppc-coordinator --example discrete_gain;
# default target/release). For each scenario (deploy/fleets/panda-<s>.toml), period and armature
# it writes a variant manifest (dt and `panda.armature` changed, nothing else), runs it lockstep,
# reads the recording back with `coordinator analyze --json`, computes the velocity loop's
# discrete gain along the reference (examples/discrete_gain.rs) and prints one table row.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-$root/target/release}
out=${2:-$root/out/armature-sweep}
dts=${3:-"0.001 0.0001"}
armatures=${4:-"0 0.01 0.05 0.1 0.2"}
scenarios=${5:-"nominal payload disturbed"}
mkdir -p "$out/manifests"

# variant SCENARIO DT ARMATURE -> path of the manifest with that period and motor inertia
variant() {
  local src=$root/deploy/fleets/panda-$1.toml dst=$out/manifests/panda-$1-dt$2-a$3.toml
  # the period, and the shipped armature (if any) taken out before this one goes in
  sed -E -e "s/^dt = .*/dt = $2/" -e 's/armature = [0-9.eE+-]+(, )?//' -e '/^panda = \{ *\}$/d' \
    "$src" > "$dst"
  if grep -q '^panda = { ' "$dst"; then
    sed -i "s/^panda = { /panda = { armature = $3, /" "$dst"
  else
    echo "panda = { armature = $3 }" >> "$dst"
  fi
  echo "$dst"
}

echo "| scenario | dt (ms) | armature (kg·m²) | max λ(M⁻¹) (1/(kg·m²)) | gain at ρ_v = q_v | worst \|e_x\|/ρ_x | worst \|e_v\|/ρ_v | worst \|u\|/ū | funnels kept | time outside ρ_v (s) |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for s in $scenarios; do
  for dt in $dts; do
    for a in $armatures; do
      m=$(variant "$s" "$dt" "$a")
      run=$out/panda-$s-dt$dt-a$a
      if [ ! -s "$run/analyze.json" ]; then # a run already analysed is not run again
        "$bin/coordinator" run "$m" --time-mode lockstep --out "$run" --no-plots \
          --verdict report > "$run.log" 2>&1 || { echo "run failed: see $run.log" >&2; exit 1; }
        "$bin/coordinator" analyze --json "$run/run.mcap" > "$run/analyze.json"
      fi
      gain="lambda_max_minv=nan gain_at_q_v=nan"
      [ -x "$bin/examples/discrete_gain" ] && gain=$("$bin/examples/discrete_gain" "$m")
      python3 - "$s" "$dt" "$a" "$run/analyze.json" "$gain" <<'EOF'
import json, re, sys
s, dt, a, path, gain = sys.argv[1:]
r = json.load(open(path))["robots"][0]
lam = re.search(r"lambda_max_minv=(\S+)", gain).group(1)
g = re.search(r"gain_at_q_v=(\S+)", gain).group(1)
kept = r["ticks_outside_x"] == 0 and r["ticks_outside_v"] == 0
print(f"| {s} | {float(dt) * 1e3:g} | {a} | {float(lam):.1f} | {float(g):.2f} | "
      f"{r['worst_ex_ratio']:.3f} | {r['worst_ev_ratio']:.3f} | {r['worst_u_ratio']:.3f} | "
      f"{'yes' if kept else '**no**'} | {r['time_outside_v']:.2f} |")
EOF
    done
  done
done
