#!/usr/bin/env bash
# Runs, on one real GPU and in one go, `mvlift bench --json` at the paper's size over Vulkan and the
# PyTorch version of the same step (bench/torch_step.py), then prints both samples/s and their
# ratio (goal: mvlift >= 1.5 x PyTorch at 8 x 16 samples per batch). Needs nothing from the
# network: a built mvlift (target/release/mvlift, or MVLIFT_BIN; otherwise it builds with
# --offline), a Vulkan driver for the GPU, and python3 with torch. Finishes in under 5 minutes:
# each run is bounded by `timeout` and by the benchmark's own --max-seconds.
#   usage: scripts/bench-gpu.sh [OUT_DIR]     (default: $OUT, else target/bench-gpu/)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-${OUT:-target/bench-gpu}}"
mkdir -p "$out"
bin="${MVLIFT_BIN:-target/release/mvlift}"
if [ ! -x "$bin" ]; then
  echo "bench-gpu: building mvlift (offline)" >&2
  timeout 180 cargo build --release --offline
fi
{ echo "date: $(date -u +%FT%TZ)"; nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null || true;
  "$bin" info 2>/dev/null || true; } | tee "$out/machine.txt" >&2

args=(--json --backend gpu --sizes paper --warmup 3 --repeats 30 --max-seconds 20 --no-cpu-baseline)
if "$bin" bench --help >/dev/null 2>&1; then
  timeout 150 "$bin" bench "${args[@]}" > "$out/mvlift.json"
else
  # Before the lead wires `mvlift bench` into main.rs, the cargo bench harness is the same code.
  echo "bench-gpu: this mvlift has no bench subcommand; using cargo bench --bench step" >&2
  timeout 200 cargo bench --offline --bench step -- "${args[@]}" > "$out/mvlift.json"
fi
timeout 90 python3 bench/torch_step.py --warmup 10 --repeats 50 > "$out/torch.json"

python3 - "$out" <<'PY'
import json, sys
d = sys.argv[1]
m = json.load(open(f"{d}/mvlift.json")); t = json.load(open(f"{d}/torch.json"))
z = [s for s in m["sizes"] if s["size"]["name"] == "paper"][0]
rows = []
for sup in ["weak", "strong"]:
    a, b = z[f"{sup}_step"]["samples_per_s"], t[f"{sup}_step"]["samples_per_s"]
    rows.append((sup, a, b, a / b))
    print(f"{sup:>6} step: mvlift {a:10.1f} samples/s   pytorch {b:10.1f} samples/s   ratio {a / b:5.2f}")
print(f"adapter: {m['machine']['adapter']}   torch: {t['torch_version']} on {t['device']}")
json.dump({"mvlift_adapter": m["machine"]["adapter"], "torch_device": t["device"],
           "steps": [{"supervision": s, "mvlift_samples_per_s": a, "torch_samples_per_s": b, "ratio": r} for s, a, b, r in rows]},
          open(f"{d}/summary.json", "w"), indent=2)
PY
