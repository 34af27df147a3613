#!/usr/bin/env bash
# Re-measure every env success rate the README and the policy cards quote (shipped policies,
# scripted baselines, shipped detector and oracle masks), one after another on one thread.
# Writes runs/remeasure/<name>/ (summary.json, success.csv, episodes.csv, success.png); the
# per-episode files are copied next to the cards by the caller.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
G=".venv/bin/openad-gym evaluate --no-progress --perception detector,oracle"
OUT=${OUT:-runs/remeasure}
$G --env OpenADTouch-v0 --policy assets/policies/OpenADTouch-v0 --goals train --episodes 200 --seed 1000 --out $OUT/touch_train
$G --env OpenADTouch-v0 --policy assets/policies/OpenADTouch-v0 --goals synonyms --episodes 200 --seed 2000 --out $OUT/touch_synonyms
$G --env OpenADGrasp-v0 --policy assets/policies/OpenADGrasp-v0 --goals train --episodes 200 --seed 1000 --out $OUT/grasp_train
$G --env OpenADGrasp-v0 --policy assets/policies/OpenADGrasp-v0 --goals synonyms --episodes 200 --seed 2000 --out $OUT/grasp_synonyms
$G --env OpenADGrasp-v0 --policy scripted --env-kwargs '{"control_mode": "pd_ee_delta_pos_yaw"}' --goals train --episodes 200 --seed 1000 --out $OUT/grasp_scripted_train
$G --env OpenADTouch-v0 --policy scripted --goals train --episodes 100 --seed 1000 --out $OUT/touch_scripted_train
.venv/bin/python bench/bench_mask_quality.py --resets 200 --threads 1 | tee $OUT/mask_quality.txt
