#!/usr/bin/env bash
# The main job: set up (idempotent), then evaluate the shipped policies on OpenADTouch-v0 and
# OpenADGrasp-v0 with the shipped detector; prints the success table, writes runs/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-2} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
exec .venv/bin/openad-gym demo "$@"
