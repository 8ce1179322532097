#!/usr/bin/env bash
# Everyone in the scene, measured on synthetic crowds (docs/synthetic.md, "Measured on 3-person crowds"):
#
# 1. association and tracking: `mvlift synth --people 3 --alone` (crowd scenes and each of
#    their people alone), then examples/people_measure.rs: the share of person-views given to the
#    right person, id switches per 1000 person-frames, and each person's triangulation error in
#    the crowd against alone;
# 2. weak training on crowds against lone subjects: the same people and motion, crowded (each
#    person of a frame one sample) or alone (one sample each), trained weak with configs/quick.toml's
#    settings and evaluated on one held-out set of people alone (other seed), `eval --split all`.
#
# Usage: scripts/people-measure.sh [OUT_DIR] [SCENES] [FRAMES] [CAMERAS]   (defaults: runs/people 8 150 12)
# Runs under nice; one training at a time. BIN and MEASURE name other builds of the two binaries
# (e.g. copies, so that a rebuild during the trainings does not change them); given, nothing is built.
set -euo pipefail
OUT=${1:-runs/people}
SCENES=${2:-8}
FRAMES=${3:-150}
CAMERAS=${4:-12}
if [ -z "${BIN:-}" ]; then
    nice -n 10 cargo build --release --bins --example people_measure
fi
BIN=${BIN:-target/release/mvlift}
MEASURE=${MEASURE:-target/release/examples/people_measure}
mkdir -p "$OUT"

synth() { # out seed scenes
    [ -f "$1/synth_manifest.json" ] || nice -n 10 $BIN synth --out "$1" --preset quick --subjects "$3" --sequences 1 \
        --frames "$FRAMES" --cameras "$CAMERAS" --people 3 --alone --no-hands --seed "$2" --quiet > "$1.synth.txt"
}
synth "$OUT/train-data" 101 "$SCENES"
synth "$OUT/test-data" 202 3

echo "== association, tracking, triangulation (train-data)"
nice -n 10 "$MEASURE" "$OUT/train-data" --json "$OUT/measure.json" | tee "$OUT/measure.txt"

# the crowd scenes and the lone copies as two datasets (links to the sequence folders)
views() { # data dir: link crowd scenes to $2/crowd, lone copies to $2/alone
    mkdir -p "$2/crowd" "$2/alone"
    for s in "$1"/synth_s*; do
        case "$(basename "$s")" in
            *_p[0-9]) ln -sfn "$(realpath "$s")" "$2/alone/" ;;
            *) ln -sfn "$(realpath "$s")" "$2/crowd/" ;;
        esac
    done
}
views "$OUT/train-data" "$OUT/train"
views "$OUT/test-data" "$OUT/test"

# the same split of the same people for both: the last two scenes validate and test
python3 - "$OUT" "$SCENES" <<'EOF'
import sys
out, n = sys.argv[1], int(sys.argv[2])
base = open("configs/quick.toml").read()
for name, seqs in (("crowd", lambda s: [f"synth_s{s:02}_m0"]), ("alone", lambda s: [f"synth_s{s:02}_m0_p{k}" for k in range(3)])):
    train = [q for s in range(n - 2) for q in seqs(s)]
    text = base.replace("train_sequences = []", f"train_sequences = {train}").replace("val_sequences = []", f"val_sequences = {seqs(n - 2)}").replace("test_sequences = []", f"test_sequences = {seqs(n - 1)}")
    assert text != base
    open(f"{out}/{name}.toml", "w").write(text.replace("'", '"'))
EOF

echo "== weak training: crowd vs alone (configs/quick.toml's settings, the same split)"
for set in crowd alone; do
    run="$OUT/weak-$set"
    [ -f "$run/results.json" ] || nice -n 10 $BIN train --config "$OUT/$set.toml" --supervision weak \
        --data "$OUT/train/$set" --out "$run" --quiet > "$run.log" 2>&1
    for test in alone crowd; do
        nice -n 10 $BIN eval --checkpoint "$run/checkpoints/best.safetensors" --data "$OUT/test/$test" --split all \
            --json "$OUT/eval-$set-on-$test.json" --quiet > "$OUT/eval-$set-on-$test.txt" 2>&1
        printf '%s model on the held-out %s set: ' "$set" "$test"
        grep -m1 "MPJPE" "$OUT/eval-$set-on-$test.txt"
    done
done
python3 - "$OUT" <<'EOF'
import json, sys
out = sys.argv[1]
m = {(s, t): json.load(open(f"{out}/eval-{s}-on-{t}.json"))["overall"]["mpjpe"] for s in ("crowd", "alone") for t in ("alone", "crowd")}
for t in ("alone", "crowd"):
    print(f"held-out {t}: weak on crowds {m['crowd', t]:.2f} mm, weak on lone subjects {m['alone', t]:.2f} mm, ratio {m['crowd', t] / m['alone', t]:.4f}")
EOF
