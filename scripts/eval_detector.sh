#!/usr/bin/env bash
# Every evaluation file the detector's model card quotes, from one checkpoint:
#   bash scripts/eval_detector.sh [CHECKPOINT] [OUT] [DATA]
# defaults: assets/detector/detector.pt, assets/detector/eval, data/procedural (made by
# `openad-gym data build --out data/procedural --shapes-per-category 150 --views 4 --seed 0`).
# Test split: closed set, OpenAD's synonyms (test only) and the closed set under a random z
# rotation, for full shapes and partial views. Validation split: our dev paraphrases (the list
# models and prompts are selected on).
set -euo pipefail
cd "$(dirname "$0")/.."
ckpt=${1:-assets/detector/detector.pt}
out=${2:-assets/detector/eval}
data=${3:-data/procedural}
run() { OMP_NUM_THREADS=${OMP_NUM_THREADS:-2} .venv/bin/openad-gym detector eval --checkpoint "$ckpt" --data "$data" --no-progress "$@"; }
mkdir -p "$out"
for task in full_shape partial_view; do
    run --split test --task "$task" --labels closed --out "$out/${task}_closed"
    run --split test --task "$task" --labels open --out "$out/${task}_open"
    run --split test --task "$task" --labels closed --rotation z --out "$out/${task}_closed_rotz"
    run --split val --task "$task" --labels dev --out "$out/val_${task}_dev"
done
