#!/usr/bin/env bash
# The view_norm experiment of docs/view_norm.md: does turning every
# view into an upright virtual camera make the lifter hold up on rolled, hand-placed cameras?
#
#   scripts/view-norm.sh [CONFIG] [OUT] [SETTING ...]
#
# Runs `mvlift compare` once per SETTING, written `VIEW_NORM:RIG` (e.g. `upright:dome`,
# `none:random`), from CONFIG (default configs/synthetic-bench.toml) with only `[model] view_norm`,
# `[data.synth] rig` and `[data] cross_rig` changed (same seeds, same budget, `input_norm` as the
# config has it), into OUT/<setting>; every model is scored on its own test split and on the
# held-out dome (other people), studio4, webcam and rolled4 sets. Then prints one table of the weak
# models: MPJPE in-rig and on every held-out rig, each over the in-rig test split, and the worst
# camera over the best within each rig; and the same for the strong models.
# A setting whose report exists is reused, so an interrupted run resumes. Runs under `nice`.
# ONLY=weak trains the weak models alone (`mvlift compare --only weak`), in half the time.
set -euo pipefail
config=${1:-configs/synthetic-bench.toml}
out=${2:-runs/view-norm}
shift $(( $# > 2 ? 2 : $# ))
settings=("$@")
[ ${#settings[@]} -gt 0 ] || settings=(none:dome upright:dome look_at_root:dome none:random upright:random look_at_root:random)
bin=${MVLIFT:-target/release/mvlift}
[ -x "$bin" ] || cargo build --release
mkdir -p "$out"
for s in "${settings[@]}"; do
  IFS=: read -r view rig <<<"$s"
  name="${view}-${rig}"
  dir="$out/$name"
  if [ -f "$dir/report/results.md" ]; then echo "reusing $dir"; continue; fi
  rm -rf "$dir"
  cfg="$out/$name.toml"
  sed -e "s/^view_norm = .*/view_norm = \"$view\"/" -e "s/^rig = .*/rig = \"$rig\"/" \
      -e 's/^cross_rig = .*/cross_rig = ["dome", "studio4", "webcam", "rolled4"]/' \
      "$config" > "$cfg"
  for key in "view_norm = \"$view\"" "rig = \"$rig\"" "cross_rig = \\["; do
    grep -q "^$key" "$cfg" || { echo "$config has no line to set for \`$key\`" >&2; exit 2; }
  done
  echo "== $name ($(date +%H:%M:%S))"
  nice -n 10 "$bin" compare --config "$cfg" --out "$dir" --quiet ${ONLY:+--only "$ONLY"} > "$dir.log" 2>&1 || { echo "$name failed: see $dir.log" >&2; exit 1; }
done
python3 scripts/cross_rig_table.py "$out" "${settings[@]}"
