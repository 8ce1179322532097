#!/usr/bin/env bash
# Starts two `mvlift train --out SAME` at once on a tiny config, N times (default 100), and counts
# how often both succeed (must be 0: the run folder's lock lets only one train in it) and how
# often exactly one does. With `fresh-data` each try also starts from a new, empty data folder, so
# the two processes race to generate the synthetic dataset and to build its cache too (both must
# then succeed into their own run folders, and agree).
#
#   scripts/concurrent-runs.sh [N] [same-out|fresh-data]    (mvlift built in target/release)
set -u
N=${1:-100}
MODE=${2:-same-out}
BIN=${MVLIFT:-$(dirname "$0")/../target/release/mvlift}
WORK=$(mktemp -d /tmp/mvlift-concurrent-XXXX)
cat > "$WORK/tiny.toml" <<TOML
seed = 42
[model]
hidden = 16
[data]
path = "$WORK/data"
views_per_frame = 4
frames_per_batch = 8
[data.synth]
subjects = 10
sequences = 1
frames = 16
cameras = 5
[train]
epochs = 2
log_every = 4
eval_batch_frames = 8
backend = "cpu"
threads = 1
TOML
both=0; one=0; none=0; disagree=0
for i in $(seq 1 "$N"); do
    if [ "$MODE" = fresh-data ]; then
        rm -rf "$WORK/data"
        outs=("$WORK/run-$i-a" "$WORK/run-$i-b")
    else
        outs=("$WORK/run-$i" "$WORK/run-$i")
    fi
    "$BIN" train --config "$WORK/tiny.toml" --out "${outs[0]}" --quiet > "$WORK/a.log" 2>&1 &
    pa=$!
    "$BIN" train --config "$WORK/tiny.toml" --out "${outs[1]}" --quiet > "$WORK/b.log" 2>&1 &
    pb=$!
    wait $pa; ra=$?
    wait $pb; rb=$?
    ok=$(( (ra == 0) + (rb == 0) ))
    case $ok in 2) both=$((both + 1));; 1) one=$((one + 1));; 0) none=$((none + 1)); tail -3 "$WORK/a.log" "$WORK/b.log";; esac
    if [ "$MODE" = same-out ]; then
        # the winner's metrics hold each validation once
        vals=$(grep -c '"split":"val"' "${outs[0]}/metrics.jsonl" 2>/dev/null || echo 0)
        [ "$vals" = 2 ] || { echo "try $i: $vals validation records"; disagree=$((disagree + 1)); }
    elif [ $ok = 2 ] && ! cmp -s "${outs[0]}/results.json" "${outs[1]}/results.json"; then
        disagree=$((disagree + 1))
    fi
    rm -rf "$WORK"/run-*
done
echo "mode $MODE, $N tries: both succeeded $both, exactly one $one, neither $none; bad folders or disagreeing results $disagree"
rm -rf "$WORK"
