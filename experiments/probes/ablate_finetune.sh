#!/usr/bin/env bash
# Fine-tuning ablations (issue 11): three fine-tunes of the shipped checkpoint on the recipe's data
# (scripts/train_default.sh step 1), run side by side on one thread each, then each evaluated on
# every val pair of the held-out houses:
#   plain     the recipe as it is (the control: what more steps alone give)
#   selfcond  --self-condition
#   lateend   --t-sampling late-end (a quarter of each batch at t = T, the step the posterior
#             mode and the goal probabilities are read from)
# --init-from starts every arm from the shipped EMA weights with a fresh optimiser; the
# self-conditioned arm's extra input channels start at zero, so all arms start from the same function.
# Each step resumes where it stopped when rerun.
set -euo pipefail
cd "$(dirname "$0")/../.."  # the repository root: every path below is relative to it
export PATH="$(pwd)/.venv/bin:$PATH"
OBSTACLE_STEPS=${OBSTACLE_STEPS:-1000}; SEMANTIC_STEPS=${SEMANTIC_STEPS:-2000}
COMMON=(--data runs/data-h60,runs/data-s360 --arch deep --head categorical --supervision truth --lr 5e-4
        --batch-size 8 --ckpt-every 500 --val-every 1000 --default-steps 25
        --init-from checkpoints/plmd-deep-h420)

arm() {  # arm NAME [extra flags]: obstacle stage, then the semantic stage on the new obstacle net
  local out=runs/ckpt/ft-$1; shift
  local resume=(); [ -f "$out/config.json" ] && resume=(--resume)
  OMP_NUM_THREADS=1 plmd train "${COMMON[@]}" "$@" --out "$out" --stage obstacle --steps "$OBSTACLE_STEPS" "${resume[@]}"
  OMP_NUM_THREADS=1 plmd train "${COMMON[@]}" "$@" --out "$out" --stage semantic --steps "$SEMANTIC_STEPS" --resume
}
# Decode the pairs into the datasets' disk caches once, not in three processes at the same time.
python -c "from plmd_cli.data.torch_dataset import LabelMapPairs as P
for split, data in (('train', 'runs/data-h60,runs/data-s360'), ('val', 'runs/data-h60')): P(data, split=split, supervision='truth')"
arm plain --t-sampling late > runs/ft-plain.log 2>&1 &
arm selfcond --t-sampling late --self-condition > runs/ft-selfcond.log 2>&1 &
arm lateend --t-sampling late-end > runs/ft-lateend.log 2>&1 &
wait

for name in plain selfcond lateend; do
  OMP_NUM_THREADS=1 plmd evaluate --data runs/data-h60 --checkpoint runs/ckpt/ft-$name --split val \
      --variants plmd,plmd_mode,free,nn_top1,chance --out runs/eval-ft-$name > runs/eval-ft-$name.log 2>&1 &
done
wait
