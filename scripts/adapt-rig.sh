#!/usr/bin/env bash
# The adaptation experiment of docs/adapt.md: a model pretrained on the dome is
# adapted, weakly and without any 3D, to another rig on N multi-view frames of ONE person, then
# tested on other people filmed by that rig; against not adapting and training from scratch on
# the same frames.
#
#   scripts/adapt-rig.sh [OUT] [RIG ...]          (default: runs/adapt studio4 webcam)
#
# OUT holds, each step reused when its output exists (an interrupted run resumes):
#   pretrain/            mvlift train --config configs/synthetic-bench.toml --supervision weak
#                        (the bench's weak model; its test split is the in-rig reference)
#   sets/<rig>-test      the rig's test set: 20 people x 500 frames, generator seed 1001, rig seed 1001
#   sets/<rig>-<N>       the footage to adapt on: one other person (seed 2002) filmed by the same
#                        cameras (rig seed 1001), one trial long enough that configs/adapt.toml's
#                        time split (0.75 / 0.15 / 0.10, gaps of 15 frames) trains on N frames
#   sets/dome-test       10 other people x 300 frames on the pretraining dome (rig seed 7): what
#                        adapting forgets
#   <rig>/<variant>-<N>/ one run each, from configs/adapt.toml (views_per_frame = the rig's
#                        cameras): adapt (--init, batch norm frozen, the model's input statistics,
#                        half the batches from the dome's training data: --mix), nomix (adapt
#                        without --mix), refit (adapt, input statistics refitted), batchbn (adapt,
#                        init_bn_stats = "batch"), scratch (no --init, no mixing: the bench's
#                        network, learning rate and orthographic epochs on the same frames)
# Every run is scored with `mvlift eval --split all` on sets/<rig>-test and sets/dome-test; then
# one table per rig is printed. ADAPT_FRAMES (default "100 300 1000 3000") and ADAPT_VARIANTS
# (default "adapt nomix refit batchbn scratch") choose the runs. Runs one training at a time, under nice.
set -euo pipefail
out=${1:-runs/adapt}
shift $(( $# > 0 ? 1 : 0 ))
rigs=("$@")
[ ${#rigs[@]} -gt 0 ] || rigs=(studio4 webcam)
frames=(${ADAPT_FRAMES:-100 300 1000 3000})
variants=(${ADAPT_VARIANTS:-adapt nomix refit batchbn scratch})
bin=${MVLIFT:-target/release/mvlift}
[ -x "$bin" ] || cargo build --release
run() { nice -n 10 "$bin" "$@"; }
mkdir -p "$out/sets"

# The synth config of a set: generator seed, rig seed, people, frames, rig; the bench's motion mix.
synth_set() { # DIR RIG SEED RIG_SEED SUBJECTS FRAMES [CAMERAS] [SEQUENCES]
  local dir=$1 rig=$2 seed=$3 rig_seed=$4 subjects=$5 n=$6 cams=${7:-} seqs=${8:-1}
  [ -f "$dir/synth_manifest.json" ] && return
  rm -rf "$dir"
  printf 'seed = %s\nrig_seed = %s\nsubjects = %s\nsequences_per_subject = %s\nframes_per_sequence = %s\nhands = false\n[motion]\nmocap = 0.5\nprocedural = 0.5\n' \
    "$seed" "$rig_seed" "$subjects" "$seqs" "$n" > "$dir.toml"
  run synth --out "$dir" --config "$dir.toml" --rig "$rig" ${cams:+--cameras "$cams"} --quiet > "$dir.log" 2>&1
}

pre=$out/pretrain
if [ ! -f "$pre/results.json" ]; then
  rm -rf "$pre"
  echo "== pretraining on the dome"
  run train --config configs/synthetic-bench.toml --supervision weak --out "$pre" --quiet > "$pre.log" 2>&1
fi
synth_set "$out/sets/dome-test" dome 1001 7 10 300 16
run_eval() { # CHECKPOINT SET JSON
  [ -f "$3" ] || run eval --checkpoint "$1" --data "$2" --split all --json "$3" --quiet > "${3%.json}.log" 2>&1
}
run_eval "$pre/checkpoints/best.safetensors" "$out/sets/dome-test" "$pre/eval-dome-test.json"
dome_train=$(ls -d .mvlift-cache/synth-bench/synth-* | head -n 1)

for rig in "${rigs[@]}"; do
  test_set=$out/sets/$rig-test
  synth_set "$test_set" "$rig" 1001 1001 20 500
  run_eval "$pre/checkpoints/best.safetensors" "$test_set" "$pre/eval-$rig-test.json"
  views=$(find "$test_set" -mindepth 3 -maxdepth 3 -type d -path '*/openpose/hd_*' | sed 's|/openpose/.*||' | sort | uniq -c | head -n 1 | awk '{print $1}')
  mkdir -p "$out/$rig"
  if [ "${ADAPT_INRIG:-0}" = 1 ]; then
    # the rig's own reference: the bench's weak training from scratch on 20 other people filmed
    # by the same cameras (seed 4004: 20 x 2 x 500 frames, split by sequence)
    big=$out/sets/$rig-big dir=$out/$rig/inrig
    synth_set "$big" "$rig" 4004 1001 20 500 "" 2
    if [ ! -f "$dir/results.json" ]; then
      rm -rf "$dir"
      sed -e "s/^views_per_frame = .*/views_per_frame = $views/" -e 's/^source = .*/source = "panoptic"/' \
          -e "s|^path = .*|path = \"$big\"|" -e 's/^cross_rig = .*/cross_rig = []/' configs/synthetic-bench.toml > "$dir.toml"
      echo "== $rig in-rig"
      run train --config "$dir.toml" --out "$dir" --quiet > "$dir.log" 2>&1 || { echo "$rig in-rig failed: see $dir.log" >&2; exit 1; }
    fi
    run_eval "$dir/checkpoints/best.safetensors" "$test_set" "$dir/eval-$rig-test.json"
  fi
  for n in "${frames[@]}"; do
    # usable frame numbers for a train fraction of 0.75, plus the two gaps of 15
    len=$(python3 -c "print(round($n / 0.75) + 30)")
    synth_set "$out/sets/$rig-$n" "$rig" 2002 1001 1 "$len"
    for v in "${variants[@]}"; do
      dir=$out/$rig/$v-$n
      if [ ! -f "$dir/results.json" ]; then
        rm -rf "$dir"
        cfg=$dir.toml
        sed -e "s/^views_per_frame = .*/views_per_frame = $views/" configs/adapt.toml > "$cfg"
        init=(--init "$pre/checkpoints/best.safetensors")
        mix=(--mix "$dome_train")
        case $v in
          adapt) ;;
          nomix) mix=() ;;
          refit) sed -i 's/^init_input_stats = .*/init_input_stats = "refit"/' "$cfg" ;;
          batchbn) sed -i 's/^init_bn_stats = .*/init_bn_stats = "batch"/' "$cfg" ;;
          scratch)
            init=() mix=()
            sed -i -e 's/^\[model\]$/[model]\nhidden = 256\nblocks = 2\nvisibility_input = true\ninput_norm = "camera"/' \
                   -e 's/^lr = .*/lr = 0.0005/' -e 's/^ortho_epochs = .*/ortho_epochs = 2/' "$cfg" ;;
          *) echo "unknown variant $v" >&2; exit 2 ;;
        esac
        echo "== $rig $v $n"
        run train --config "$cfg" --data "$out/sets/$rig-$n" "${init[@]}" "${mix[@]}" --out "$dir" --quiet > "$dir.log" 2>&1 || { echo "$rig $v $n failed: see $dir.log" >&2; exit 1; }
      fi
      run_eval "$dir/checkpoints/best.safetensors" "$test_set" "$dir/eval-$rig-test.json"
      run_eval "$dir/checkpoints/best.safetensors" "$out/sets/dome-test" "$dir/eval-dome-test.json"
    done
  done
done

python3 - "$out" "${rigs[*]}" "${frames[*]}" "${variants[*]}" <<'PY'
import json, re, sys
out, rigs, frames, variants = sys.argv[1], sys.argv[2].split(), sys.argv[3].split(), sys.argv[4].split()
mpjpe = lambda path: json.load(open(path))["overall"]["mpjpe"]
in_rig = mpjpe(f"{out}/pretrain/results.json")
dome0 = mpjpe(f"{out}/pretrain/eval-dome-test.json")
print(f"in-rig (the pretrained model's dome test split): {in_rig:.2f} mm; dome, other people: {dome0:.2f} mm")
for rig in rigs:
    none = mpjpe(f"{out}/pretrain/eval-{rig}-test.json")
    print(f"\n{rig}: not adapted {none:.2f} mm ({none / in_rig:.3f}x in-rig)")
    try:
        own = mpjpe(f"{out}/{rig}/inrig/eval-{rig}-test.json")
        print(f"{rig}: trained weakly from scratch on 20 other people of the rig (16 000 frames): {own:.2f} mm ({own / in_rig:.3f}x in-rig)")
    except FileNotFoundError:
        pass
    print("| frames | run | trained on | best epoch | val before / best (tri.) | rig test MPJPE | x in-rig | x not adapted | dome test MPJPE |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for n in frames:
        for v in variants:
            d = f"{out}/{rig}/{v}-{n}"
            log = open(f"{d}.log").read()
            used = re.search(r"training (\d+) frames", log).group(1)
            best = re.search(r"best epoch (\d+)", log).group(1)
            before = re.search(r"before training \| validation MPJPE\s+([\d.]+)", log)
            vals = [float(x) for x in re.findall(r"validation MPJPE\s+([\d.]+) mm", log)]
            val = f"{before.group(1) if before else '-'} / {min(vals):.2f}"
            t, dm = mpjpe(f"{d}/eval-{rig}-test.json"), mpjpe(f"{d}/eval-dome-test.json")
            print(f"| {n} | {v} | {used} | {best} | {val} | {t:.2f} | {t / in_rig:.3f} | {t / none:.3f} | {dm:.2f} |")
PY
