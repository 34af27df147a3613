#!/usr/bin/env bash
# PPO from the shipped recipe (agents/hyperparams/ppo.yaml) over several seeds, two at a time (one
# per core, one torch thread each), each to a step budget, with its learning curve (curves.csv:
# the same 50 validation episodes, seeds 5000+, every CURVE_EVERY steps). Stints: run it again and
# each seed resumes from its newest checkpoint (a finished seed is skipped), so a budget longer
# than a session is reached over several. At the end it gathers the seeds' curves into
# $RUNS/curves.csv and curves.png (openad-gym curves).
#
#   bash scripts/train_seeds.sh ENV ROUTE BUDGET [SEEDS...]
#   bash scripts/train_seeds.sh OpenADGrasp-v0 ppo_scratch 3000000 0 1 2
#
# Extra train flags go in TRAIN_ARGS (e.g. TRAIN_ARGS='--env-kwargs {"reward_mode":"sparse"}'). FROM
# starts each seed from a policy folder instead of from scratch (a fine-tune; later stints resume
# the seed's own checkpoints):
#   FROM=assets/policies/OpenADGrasp-v0 bash scripts/train_seeds.sh OpenADGrasp-v0 finetune 500000 0 1 2
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1 MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
[ $# -ge 3 ] || { echo "usage: $0 ENV ROUTE BUDGET [SEEDS...]" >&2; exit 2; }
env_id=$1 route=$2 budget=$3
shift 3
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(0 1 2)
RUNS=${RUNS:-runs/$env_id/$route}
CURVE_EVERY=${CURVE_EVERY:-100000}
mkdir -p "$RUNS"

one_seed() {
    local seed=$1 out="$RUNS/s$1"
    if [ -d "$out/final" ]; then
        echo "seed $seed: finished ($out/final)"
        return 0
    fi
    local from=()
    if [ -d "$out/checkpoints" ] && ls "$out/checkpoints" | grep -q '^step_'; then
        from=(--resume "$out")
    elif [ -n "${FROM:-}" ]; then
        from=(--resume "$FROM")
    fi
    # shellcheck disable=SC2086
    .venv/bin/openad-gym train --env "$env_id" --seed "$seed" --timesteps "$budget" --out "$out" \
        --route "$route" --curve-every "$CURVE_EVERY" --no-progress "${from[@]}" ${TRAIN_ARGS:-} \
        > "$out.log" 2>&1
}

pids=()
for seed in "${seeds[@]}"; do
    one_seed "$seed" &
    pids+=($!)
    if [ ${#pids[@]} -ge 2 ]; then
        wait "${pids[0]}"
        pids=("${pids[@]:1}")
    fi
done
for pid in "${pids[@]}"; do wait "$pid"; done
curves=()
for seed in "${seeds[@]}"; do
    [ -f "$RUNS/s$seed/curves.csv" ] && curves+=("$RUNS/s$seed")
done
[ ${#curves[@]} -gt 0 ] && .venv/bin/openad-gym curves "${curves[@]}" --out "$RUNS"
