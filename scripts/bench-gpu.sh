#!/usr/bin/env bash
# Runs, on one real GPU and in one go, `mvlift bench --json` over Vulkan at the paper's size
# (width 1024) and at width 2048 (same batch, 8 x 16 samples), and the PyTorch version of the
# same steps (bench/torch_step.py, when torch is there), then prints for each width: samples/s of
# both and their ratio (goal: mvlift >= 1.5 x PyTorch), the linear tiles the products chose, the
# products' TFLOP/s and the square product's against the device's FP32 peak, and what several
# steps per submission save. Needs nothing from the network: a built mvlift (target/release/mvlift,
# or MVLIFT_BIN; otherwise it builds with --offline), a Vulkan driver for the GPU, python3 (torch
# optional). Finishes in under 5 minutes: each run is bounded by `timeout` and by the benchmark's
# own --max-seconds; the first run on a device also times the tile candidates (seconds), which the
# tile cache keeps for the second.
#   usage: scripts/bench-gpu.sh [OUT_DIR]     (default: $OUT, else target/bench-gpu/)
#   GPU_FP32_TFLOPS=67 overrides the FP32 peak looked up from the adapter's name.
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

# Width 2048 at the paper's batch and skeleton, as a config the bench reads (`--sizes config`).
cat > "$out/h2048.toml" <<'TOML'
[model]
hidden = 2048
blocks = 2
dropout = 0.5
visibility_input = false
[data]
skeleton = "body"
views_per_frame = 16
frames_per_batch = 8
TOML

args=(--json --backend gpu --sizes paper,config --config "$out/h2048.toml" --warmup 3 --repeats 20 --max-seconds 15 --no-cpu-baseline)
timeout 200 "$bin" bench "${args[@]}" > "$out/mvlift.json"
for h in 1024 2048; do
  if timeout 45 python3 bench/torch_step.py --hidden "$h" --warmup 10 --repeats 50 > "$out/torch-$h.json" 2> "$out/torch-$h.err"; then :; else
    echo "bench-gpu: PyTorch at width $h did not run (see $out/torch-$h.err)" >&2; rm -f "$out/torch-$h.json"; fi
done

python3 - "$out" <<'PY'
import json, os, sys
d = sys.argv[1]
m = json.load(open(f"{d}/mvlift.json"))
adapter = m["machine"]["adapter"] or ""
# FP32 (non-tensor) peaks in TFLOP/s, from the vendors' data sheets; the first name that the
# adapter's name contains wins. GPU_FP32_TFLOPS overrides.
peaks = [("H200", 67.0), ("H100 PCIe", 51.2), ("H100", 66.9), ("A100", 19.5), ("L40S", 91.6),
         ("RTX 4090", 82.6), ("M3 Max", 16.4), ("M2 Max", 13.6), ("M1 Max", 10.4)]
peak = float(os.environ["GPU_FP32_TFLOPS"]) if os.environ.get("GPU_FP32_TFLOPS") else next(
    (p for name, p in peaks if name.lower() in adapter.lower()), None)
print(f"adapter: {adapter}   FP32 peak: {peak if peak else 'unknown (set GPU_FP32_TFLOPS)'} TFLOP/s")
summary = {"adapter": adapter, "fp32_peak_tflops": peak, "sizes": []}
for z in m["sizes"]:
    h = z["size"]["spec"]["hidden"]
    t = json.load(open(f"{d}/torch-{h}.json")) if os.path.exists(f"{d}/torch-{h}.json") else None
    print(f"\nwidth {h}, {z['samples_per_batch']} samples per batch")
    row = {"hidden": h}
    for sup in ["weak", "strong"]:
        a = z[f"{sup}_step"]["samples_per_s"]
        b = t[f"{sup}_step"]["samples_per_s"] if t else None
        ratio = f"ratio {a / b:5.2f}" if b else "(no PyTorch)"
        print(f"  {sup:>6} step: mvlift {a:10.1f} samples/s   pytorch {b or float('nan'):10.1f} samples/s   {ratio}")
        row[f"{sup}_mvlift_samples_per_s"], row[f"{sup}_torch_samples_per_s"] = a, b
    if z.get("weak_step_batched"):
        print(f"  weak step, 8 to a submission: {z['weak_step_batched']['samples_per_s']:.1f} samples/s"
              f" ({100 * z['batched_saving']:.1f} % saved)")
    lin = z["linear"]
    gpu_tflops = lin["gpu"]["total_gflops"] / 1e3
    sq = lin["gpu_square"]
    share = lambda x: f" = {100 * x / peak:.1f} % of peak" if peak else ""
    print(f"  products: {gpu_tflops:.2f} TFLOP/s{share(gpu_tflops)}; square {sq['n']}^3 with {sq['tile']}:"
          f" {sq['gflops'] / 1e3:.2f} TFLOP/s{share(sq['gflops'] / 1e3)}; the products at {100 * lin['network_over_square']:.0f} % of the square")
    for p in z["kernels"]["products"]:
        print(f"    {p['product']:<16} C {p['m']}x{p['n']}, k {p['k']}: {p['tile']} ({p['source']})")
    fam = {f["family"]: f["timing"]["median_ms"] for f in z["kernel_families"]["families"]}
    step = z["weak_step"]["timing"]["median_ms"]
    print("  families (% of the weak step): " + ", ".join(f"{k} {100 * v / step:.1f}" for k, v in fam.items()))
    row.update(products_tflops=gpu_tflops, square_tflops=sq["gflops"] / 1e3, square_tile=sq["tile"],
               tiles=z["kernels"]["products"], families_ms=fam, weak_step_ms=step)
    summary["sizes"].append(row)
json.dump(summary, open(f"{d}/summary.json", "w"), indent=2)
PY
