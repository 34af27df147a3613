#!/usr/bin/env bash
# The shipped OpenADGrasp-v0 policy from nothing, in step budgets (no wall-clock cap):
#   1. 1,200 episodes of the scripted planner under the grasp primitive, with the grasp proposal in
#      the observation and the shipped detector (episodes planned from seed 0; the successful
#      ones are kept) as a Minari dataset (about 18 min on one core);
#   2. behaviour cloning into SB3's PPO policy (MultiInputPolicy [256, 256], the PPO section of
#      agents/hyperparams/ppo.yaml), 20,000 gradient steps (about 3 min).
# Usage: bash scripts/train_grasp.sh [POLICY_FOLDER]   (default runs/grasp/bc; the dataset goes to
# $MINARI_DATASETS_PATH or runs/minari). PPO fine-tuning from it is one more command (not shipped:
# it did not improve on the clone, assets/policies/OpenADGrasp-v0/card.md):
#   openad-gym train --env OpenADGrasp-v0 --resume POLICY_FOLDER --freeze-normalization --timesteps 300000 --out RUN
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
out=${1:-runs/grasp/bc}
G=.venv/bin/openad-gym
$G demos collect --env OpenADGrasp-v0 --episodes 1200 --seed 0 \
    --env-kwargs '{"grasp_proposal": true, "control_mode": "pd_ee_delta_pos_yaw_grasp"}' \
    --dataset-id openad/grasp-proposal1200-v0 --overwrite --no-progress
$G demos bc --dataset openad/grasp-proposal1200-v0 --out "$out" --steps 20000 --seed 0 --overwrite --no-progress
