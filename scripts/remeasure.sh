#!/usr/bin/env bash
# Re-measure every env success rate the README and the policy cards quote (shipped policies,
# scripted baselines; shipped detector and oracle masks on the same episodes), plus the env's
# mask quality. Two streams, one per core, one torch thread each (the detector's float sums
# depend on the thread count). Writes $OUT/<name>/ (summary.json, success.csv, episodes.csv,
# success.png) and $OUT/mask_quality.json.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
OUT=${OUT:-runs/remeasure}
mkdir -p "$OUT"
E=".venv/bin/openad-gym evaluate --no-progress --overwrite --perception detector,oracle"
touch_stream() {
    $E --env OpenADTouch-v0 --policy assets/policies/OpenADTouch-v0 --goals train --episodes 200 --seed 1000 --out $OUT/touch_train
    $E --env OpenADTouch-v0 --policy assets/policies/OpenADTouch-v0 --goals synonyms --episodes 200 --seed 2000 --out $OUT/touch_synonyms
    $E --env OpenADTouch-v0 --policy scripted --goals train --episodes 200 --seed 1000 --out $OUT/touch_scripted_train
    $E --env OpenADTouch-v0 --policy ground-truth --goals train --episodes 200 --seed 1000 --out $OUT/touch_ground_truth_train
    .venv/bin/python bench/bench_mask_quality.py --resets 200 --threads 1 > $OUT/mask_quality.txt
}
grasp_stream() {
    $E --env OpenADGrasp-v0 --policy assets/policies/OpenADGrasp-v0 --goals train --episodes 200 --seed 1000 --out $OUT/grasp_train
    $E --env OpenADGrasp-v0 --policy assets/policies/OpenADGrasp-v0 --goals synonyms --episodes 200 --seed 2000 --out $OUT/grasp_synonyms
    $E --env OpenADGrasp-v0 --policy scripted --goals train --episodes 200 --seed 1000 --out $OUT/grasp_scripted_train
}
touch_stream > "$OUT/touch_stream.log" 2>&1 &
t=$!
grasp_stream > "$OUT/grasp_stream.log" 2>&1
wait $t
grep -h "overall" "$OUT"/*_stream.log
