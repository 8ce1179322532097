#!/usr/bin/env bash
# The cross-rig experiment of docs/cross-rig.md: what makes a lifter hold up on
# a rig it was not trained on.
#
#   scripts/cross-rig.sh [CONFIG] [OUT] [SETTING ...]
#
# Runs `mvlift compare` once per SETTING, written `INPUT_NORM:RIG[:RARE_POSES]` (e.g.
# `pixels:dome`, `camera:random:0.2`), from CONFIG (default configs/synthetic-bench.toml) with
# only `[model] input_norm`, `[data.synth] rig`, `[data.synth] rare_poses` and `[data] cross_rig`
# changed (same seeds, same budget), into OUT/<setting>; every model is scored on held-out test
# sets of the dome (other people) and of the studio4 and webcam rigs. Then prints one table of the
# weak models: MPJPE on the held-out dome, studio4 and webcam sets and studio4 / dome.
# A setting whose report exists is reused, so an interrupted run resumes.
set -euo pipefail
config=${1:-configs/synthetic-bench.toml}
out=${2:-runs/cross-rig}
shift $(( $# > 2 ? 2 : $# ))
settings=("$@")
[ ${#settings[@]} -gt 0 ] || settings=(pixels:dome camera:dome pose_scale:dome pixels:random)
bin=${MVLIFT:-target/release/mvlift}
[ -x "$bin" ] || cargo build --release
mkdir -p "$out"
for s in "${settings[@]}"; do
  IFS=: read -r input rig rare <<<"$s"
  rare=${rare:-0.0}
  name="${input}-${rig}-${rare}"
  dir="$out/$name"
  if [ -f "$dir/report/results.md" ]; then echo "reusing $dir"; continue; fi
  rm -rf "$dir"
  cfg="$out/$name.toml"
  sed -e "s/^input_norm = .*/input_norm = \"$input\"/" -e "s/^rig = .*/rig = \"$rig\"/" \
      -e "s/^rare_poses = .*/rare_poses = $rare/" -e 's/^cross_rig = .*/cross_rig = ["dome", "studio4", "webcam"]/' \
      "$config" > "$cfg"
  for key in "input_norm = \"$input\"" "rig = \"$rig\"" "rare_poses = $rare" "cross_rig = \\["; do
    grep -q "^$key" "$cfg" || { echo "$config has no line to set for \`$key\`" >&2; exit 2; }
  done
  echo "== $name"
  "$bin" compare --config "$cfg" --out "$dir" --quiet > "$dir.log" 2>&1 || { echo "$name failed: see $dir.log" >&2; exit 1; }
done
python3 - "$out" "${settings[@]}" <<'PY'
import sys
out, settings = sys.argv[1], sys.argv[2:]
def cross_rig(path):
    """{rig: (strong MPJPE, weak MPJPE)} from results.md's Cross-rig table."""
    lines = open(path).read().split("## Cross-rig", 1)[1].splitlines()
    rows = [l for l in lines if l.startswith("| ") and not l.startswith("| Rig") and "---" not in l]
    table = {}
    for l in rows:
        c = [x.strip() for x in l.strip().strip("|").split("|")]
        # Rig, Frames, then per run (strong, weak): MPJPE, P-MPJPE, N-MPJPE, PCK, x in-rig,
        # worst / best camera
        table[c[0]] = (float(c[2]), float(c[8]))
    return table
print("| input | training rig | rare poses | weak: test split | dome (held out) | studio4 | webcam | studio4 / dome | strong: dome | strong: studio4 |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
for s in settings:
    input, rig, *rest = s.split(":")
    rare = rest[0] if rest else "0.0"
    t = cross_rig(f"{out}/{input}-{rig}-{rare}/report/results.md")
    split = next(v for k, v in t.items() if k.startswith("test split"))
    d, s4, wc = t["dome (held out)"], t["studio4"], t["webcam"]
    print(f"| {input} | {rig} | {rare} | {split[1]:.2f} | {d[1]:.2f} | {s4[1]:.2f} | {wc[1]:.2f} | {s4[1] / d[1]:.3f} | {d[0]:.2f} | {s4[0]:.2f} |")
PY
