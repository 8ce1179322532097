#!/usr/bin/env bash
# Runs, on this machine's CPU and in one go, mvlift's CPU backend (`mvlift bench --backend cpu`)
# and the PyTorch version of the same step (bench/torch_step.py --device cpu) with the same number
# of threads, at the paper's size (width 1024, 8 x 16 samples) and at width 128 (same batch), and
# prints both samples/s and their ratio (issue 29's goals at width 1024: the strong step >= 1.5 x
# PyTorch, the weak step >= 2.2 x), and mvlift's products against its GEMM's ceiling (one large
# product on the same threads, `mvlift bench`'s cpu_ceiling; goal >= 85 %).
# Needs nothing from the network: a built mvlift (MVLIFT_BIN, else $CARGO_TARGET_DIR or target, /release/mvlift; otherwise
# it builds with --offline) and a python with torch (TORCH_PYTHON, else python3). CI never runs it.
#   usage: scripts/bench-cpu.sh [THREADS] [OUT_DIR]   (default: every core; $OUT, else target/bench-cpu/)
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${1:-$(nproc)}"
out="${2:-${OUT:-target/bench-cpu}}"
mkdir -p "$out"
bin="${MVLIFT_BIN:-${CARGO_TARGET_DIR:-target}/release/mvlift}"
if [ ! -x "$bin" ]; then
  echo "bench-cpu: building mvlift (offline)" >&2
  timeout 300 cargo build --release --offline
fi
py="${TORCH_PYTHON:-python3}"
{ echo "date: $(date -u +%FT%TZ)"; grep -m1 "model name" /proc/cpuinfo || true; echo "cores: $(nproc), threads: $threads";
  uptime; } | tee "$out/machine.txt" >&2

# Width 128 with the paper's batch and input (8 x 16 samples, 2D only, dropout 0.5): the quick
# config with those keys changed, so the only difference from the paper size is the width.
sed -e 's/^views_per_frame = .*/views_per_frame = 16/' -e 's/^frames_per_batch = .*/frames_per_batch = 8/' \
    -e 's/^visibility_input = .*/visibility_input = false/' -e 's/^dropout = .*/dropout = 0.5/' \
    -e 's/^hidden = .*/hidden = 128/' -e 's/^cameras = [0-9][0-9]*$/cameras = 16/' configs/quick.toml > "$out/width128.toml"

# Interleaved, so that a change in the machine's load hits both programs alike.
args=(--json --backend cpu --threads "$threads" --warmup 3 --repeats 30 --max-seconds 20 --config "$out/width128.toml")
# PyTorch twice per width: with its default OpenMP threads, which spin while waiting, and with
# OMP_WAIT_POLICY=PASSIVE, which sleep; on a busy machine spinning costs PyTorch up to 10x, so the
# ratio is taken against the faster of the two, per step.
torch() {
  timeout 300 "$py" bench/torch_step.py --device cpu --threads "$threads" "$@" 2>/dev/null
}
timeout 300 "$bin" bench "${args[@]}" --sizes paper > "$out/mvlift-1024.json"
torch --hidden 1024 --warmup 5 --repeats 30 > "$out/torch-1024.json"
OMP_WAIT_POLICY=PASSIVE torch --hidden 1024 --warmup 5 --repeats 30 > "$out/torch-passive-1024.json"
timeout 300 "$bin" bench "${args[@]}" --sizes config > "$out/mvlift-128.json"
torch --hidden 128 --warmup 10 --repeats 100 > "$out/torch-128.json"
OMP_WAIT_POLICY=PASSIVE torch --hidden 128 --warmup 10 --repeats 100 > "$out/torch-passive-128.json"

"$py" - "$out" <<'PY'
import json, sys
d = sys.argv[1]
rows = []
for width in ["1024", "128"]:
    m = json.load(open(f"{d}/mvlift-{width}.json"))
    ts = {"spin": json.load(open(f"{d}/torch-{width}.json")), "passive": json.load(open(f"{d}/torch-passive-{width}.json"))}
    z = m["sizes"][0]
    for t in ts.values():
        assert z["size"]["spec"]["hidden"] == int(width) == t["hidden"], (z["size"], t["hidden"])
        assert z["samples_per_batch"] == t["samples_per_step"], (z["samples_per_batch"], t["samples_per_step"])
    for sup in ["weak", "strong"]:
        a = z[f"{sup}_step"]
        wait, t = max(ts.items(), key=lambda kv: kv[1][f"{sup}_step"]["samples_per_s"])
        b = t[f"{sup}_step"]
        r = a["samples_per_s"] / b["samples_per_s"]
        other = ts["passive" if wait == "spin" else "spin"][f"{sup}_step"]["median_ms"]
        rows.append({"width": int(width), "supervision": sup, "mvlift_ms": a["timing"]["median_ms"], "torch_ms": b["median_ms"],
                     "torch_omp_wait": wait, "torch_other_wait_ms": other,
                     "mvlift_samples_per_s": a["samples_per_s"], "torch_samples_per_s": b["samples_per_s"], "ratio": r})
        print(f"width {width:>4} {sup:>6} step: mvlift {a['samples_per_s']:9.1f} samples/s ({a['timing']['median_ms']:7.2f} ms)   "
              f"pytorch {b['samples_per_s']:9.1f} samples/s ({b['median_ms']:7.2f} ms, {wait}; {other:.2f} ms the other way)   ratio {r:5.2f}")
ceilings = []
for width in ["1024", "128"]:
    z = json.load(open(f"{d}/mvlift-{width}.json"))["sizes"][0]
    c = z.get("cpu_ceiling")
    if c is None:  # an mvlift from before the ceiling (MVLIFT_BIN=an older build)
        continue
    ceilings.append({"width": int(width), "products_gflops": z["linear"]["cpu"]["total_gflops"], "ceiling_gflops": c["gflops"],
                     "ceiling_n": c["n"], "products_over_ceiling": c["products_over_ceiling"]})
    print(f"width {width:>4} products: {z['linear']['cpu']['total_gflops']:7.1f} GFLOP/s, {100 * c['products_over_ceiling']:4.0f} % of the "
          f"ceiling ({c['gflops']:.1f} GFLOP/s, one {c['n']} x {c['n']} x {c['n']} product on {c['threads']} threads)")
print(f"threads: mvlift {m['threads']}, pytorch {ts['spin']['threads']}; torch {ts['spin']['torch_version']}")
json.dump({"steps": rows, "ceilings": ceilings}, open(f"{d}/summary.json", "w"), indent=2)
PY
