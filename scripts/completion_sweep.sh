#!/usr/bin/env bash
# Completion sweep (HeadCraft Fig. 7, Sec. 4.3): held-out synthetic heads observed by one
# depth frame (frontal, side) at 100 / 10 / 1 % of its points, completed by both routes of
# `headcraft complete`; each summary.json scores the completion, the bare fitted head and
# the mean-map head against the ground truth (distances both ways, seen / unseen apart).
#
#   scripts/completion_sweep.sh RUN OUT [SUBJECTS] [MODEL]
#
# RUN: a `headcraft train` run on registrations of the same head model (6-channel training
# samples); OUT: a new folder (held-out heads in OUT/heldout, results in OUT/results,
# the table in OUT/table.csv). The held-out heads use a seed no training set used.
set -euo pipefail
run=${1:?RUN}
out=${2:?OUT}
subjects=${3:-4}
model=${4:-ict}
bin=${HEADCRAFT:-target/release/headcraft}
mkdir -p "$out"
"$bin" synth --count "$subjects" --expressions 1 --seed 90210 --model "$model" \
    --out "$out/heldout" --json > "$out/synth.json"
rows="$out/table.csv"
echo "subject,view,fraction,route,who,region,accuracy_mm,completeness_mm" > "$rows"
for leaf in "$out"/heldout/*/neutral; do
    subject=$(basename "$(dirname "$leaf")")
    for view in front side; do
        for fraction in 1 0.1 0.01; do
            for route in paper points; do
                dest="$out/results/$subject-$view-$fraction-$route"
                [ -e "$dest" ] && continue
                "$bin" complete --run "$run" --model "$model" --route "$route" \
                    --depth "$leaf/depth_$view.png" --camera "$leaf/camera_$view.json" \
                    --observed-fraction "$fraction" --truth "$leaf/gt_dense.ply" \
                    --out "$dest" --json > /dev/null
                python3 - "$dest/summary.json" "$subject" "$view" "$fraction" "$route" >> "$rows" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["scores"]
for who in ("completion", "bare_head", "mean_map"):
    for region in ("seen", "unseen"):
        r = s[who][region]
        mm = lambda d: "" if d is None else f"{1e3 * d['mean']:.3f}"
        print(",".join(sys.argv[2:6] + [who, region, mm(r["accuracy"]), mm(r["completeness"])]))
PY
            done
        done
    done
done
echo "table: $rows"
