#!/usr/bin/env bash
# The shipped OpenADGrasp-v0 policy from nothing, in step budgets (no wall-clock cap):
#   1. 4 x 1,200 episodes of the scripted planner under the grasp primitive, with the grasp proposal,
#      the commanded target and the gap from it to the proposal (proposal_near) in the observation
#      and the shipped detector (episodes planned from seeds 10000, 11200, 13600 and 14800, off the
#      evaluation seeds; the successful ones are kept) as four Minari datasets (v2: the planner
#      since its grasps from 6 mm above a part's top), two at a time on the two cores (about
#      22 min a round alone; 33 + 40 min measured with other jobs sharing the cores);
#   2. behaviour cloning of all four into SB3's PPO policy (MultiInputPolicy [256, 256], the PPO
#      section of agents/hyperparams/ppo.yaml), 40,000 gradient steps (about 7 min; 9 shared).
# Usage: bash scripts/train_grasp.sh [POLICY_FOLDER]   (default runs/grasp/bc; the datasets go to
# $MINARI_DATASETS_PATH or runs/minari). PPO fine-tuning from it is one more command (not shipped:
# it did not improve on the clone, assets/policies/OpenADGrasp-v0/card.md):
#   openad-gym train --env OpenADGrasp-v0 --resume POLICY_FOLDER --timesteps 300000 --out RUN
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
out=${1:-runs/grasp/bc}
G=.venv/bin/openad-gym
kw='{"grasp_proposal": true, "control_mode": "pd_ee_delta_pos_yaw_grasp", "command_obs": true, "proposal_near": true, "grasp_approach": "auto"}'
collect() {  # SEED DATASET_ID
    $G demos collect --env OpenADGrasp-v0 --episodes 1200 --seed "$1" --env-kwargs "$kw" \
        --dataset-id "$2" --overwrite --no-progress
}
collect 10000 openad/grasp-nearw1200-v3 & first=$!
collect 11200 openad/grasp-nearw1200-b-v3 & second=$!
wait "$first"; wait "$second"
collect 13600 openad/grasp-nearw1200-c-v3 & first=$!
collect 14800 openad/grasp-nearw1200-d-v3 & second=$!
wait "$first"; wait "$second"
$G demos bc --dataset openad/grasp-nearw1200-v3 openad/grasp-nearw1200-b-v3 openad/grasp-nearw1200-c-v3 \
    openad/grasp-nearw1200-d-v3 --out "$out" --steps 40000 --seed 0 --overwrite --no-progress
