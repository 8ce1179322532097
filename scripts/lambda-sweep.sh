#!/usr/bin/env bash
# The lambda / length-unit sweep of docs/results.md ("The units of the losses").
#
#   scripts/lambda-sweep.sh [CONFIG] [OUT] [SETTING ...]
#
# Trains one model per SETTING, written `SUPERVISION:UNIT:LAMBDA` (e.g. `weak:cm:0.8`,
# `strong:mm:-`; strong supervision ignores lambda), each from CONFIG (default
# configs/synthetic-bench.toml) with only those three keys changed, same seeds, into OUT/<setting>;
# then prints one table: best validation MPJPE and its epoch, test MPJPE and P-MPJPE of each.
# Default settings: the paper's lambda in cm against today's reference in mm.
# A run folder that already holds a finished run is reused, so an interrupted sweep resumes.
set -euo pipefail
config=${1:-configs/synthetic-bench.toml}
out=${2:-runs/lambda-sweep}
shift $(( $# > 2 ? 2 : $# ))
settings=("$@")
[ ${#settings[@]} -gt 0 ] || settings=(weak:mm:0.3 strong:mm:- weak:cm:0.5 weak:cm:0.8 weak:cm:0.9 strong:cm:-)
bin=${MVLIFT:-target/release/mvlift}
[ -x "$bin" ] || cargo build --release
mkdir -p "$out"
for s in "${settings[@]}"; do
  IFS=: read -r sup unit lambda <<<"$s"
  name="${sup}-${unit}"; [ "$lambda" = "-" ] || name+="-$lambda"
  dir="$out/$name"
  if grep -qs '"state": *"complete"' "$dir/status.json"; then echo "reusing $dir"; continue; fi
  rm -rf "$dir"
  cfg="$out/$name.toml"
  edits=(-e "s/^supervision = .*/supervision = \"$sup\"/" -e "s/^length_unit = .*/length_unit = \"$unit\"/")
  [ "$lambda" = "-" ] || edits+=(-e "s/^lambda = .*/lambda = $lambda/")
  sed "${edits[@]}" "$config" > "$cfg"
  grep -q "^length_unit = \"$unit\"" "$cfg" || { echo "$config has no [loss] length_unit line to set" >&2; exit 2; }
  echo "== $name"
  "$bin" train --config "$cfg" --out "$dir" --quiet > "$dir.log" 2>&1 || { echo "$name failed: see $dir.log" >&2; exit 1; }
done
python3 - "$out" "${settings[@]}" <<'PY'
import json, re, sys
out, settings = sys.argv[1], sys.argv[2:]
print("| setting | best val MPJPE (0-based epoch) | test MPJPE | test P-MPJPE |")
print("|---|---:|---:|---:|")
for s in settings:
    sup, unit, lam = s.split(":")
    d = f"{out}/{sup}-{unit}" + ("" if lam == "-" else f"-{lam}")
    recs = [json.loads(l) for l in open(f"{d}/metrics.jsonl")]
    vals = [(r["epoch"], r["val_mpjpe"]) for r in recs if r.get("split") == "val" and r.get("val_mpjpe") is not None]
    be, bv = min(vals, key=lambda t: t[1]) if vals else ("-", float("nan"))
    md = open(f"{d}/report/results.md").read()
    row = next(l for l in md.splitlines() if re.match(r"\| (Weakly|Strongly)-supervised \| (weak|strong) \|", l))
    cells = [c.strip() for c in row.strip("|").split("|")]
    print(f"| {sup}, {unit}" + ("" if lam == "-" else f", lambda {lam}") + " |" + f" {bv:.2f} ({be}) | {cells[2]} | {cells[3]} |")
PY
