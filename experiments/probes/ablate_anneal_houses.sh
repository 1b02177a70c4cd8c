#!/usr/bin/env bash
# The anneal of scripts/train_default.sh step 3b on 420 houses instead of 180 (issue 11, "more
# houses"): the same recipe (1,500 obstacle steps at --end-share 0.75, then 1,200 semantic steps;
# the one-shot baseline 1,500 steps; lr cosine-decayed from 2e-4, EMA 0.995) from the same weights
# before the anneal (git f367010, restored into runs/ckpt/pre-anneal-*), on runs/data-h60 +
# runs/data-s120 + runs/data-s240 (houses 0-419; runs/data-s240 is houses 180-419). Then the same
# evaluation as the default's record, so that scripts/paired_difference.py pairs it with
# results/eval-default. Every step resumes where it stopped when rerun. Results: the model card,
# "Annealing on 420 houses".
set -euo pipefail
cd "$(dirname "$0")/../.."  # the repository root: every path below is relative to it
export PATH="$(pwd)/.venv/bin:$PATH"

plmd collect --scenes 60 --seed 0 --out runs/data-h60 --augment 2 --workers 2
plmd collect --scenes 120 --seed 60 --out runs/data-s120 --augment 2 --val-fraction 0 --workers 2
plmd collect --scenes 240 --seed 180 --out runs/data-s240 --augment 2 --val-fraction 0 --workers 2

for name in plmd oneshot; do  # the weights both anneals of 2026-12-22 started from
  dir=runs/ckpt/pre-anneal-$name
  [ -f "$dir/model.safetensors" ] && continue
  mkdir -p "$dir"
  for f in config.json model.safetensors; do git show "f367010:checkpoints/$name-deep-h420/$f" > "$dir/$f"; done
done

from() { [ -f "$1/config.json" ] && echo --resume || echo --init-from "$2"; }  # continue, or fine-tune $2
ANNEAL=(--data runs/data-h60,runs/data-s120,runs/data-s240 --arch deep --head categorical --supervision truth
        --batch-size 8 --lr 2e-4 --lr-decay cosine --ema-decay 0.995 --ckpt-every 250 --val-every 500)
OMP_NUM_THREADS=1 plmd train "${ANNEAL[@]}" --t-sampling late-end --end-share 0.75 --default-steps 25 \
    --stage obstacle --steps 1500 --out runs/ckpt/a420-obst $(from runs/ckpt/a420-obst runs/ckpt/pre-anneal-plmd) &
OMP_NUM_THREADS=1 plmd train "${ANNEAL[@]}" --variant oneshot --steps 1500 \
    --out runs/ckpt/a420-oneshot $(from runs/ckpt/a420-oneshot runs/ckpt/pre-anneal-oneshot) &
wait
OMP_NUM_THREADS=2 plmd train "${ANNEAL[@]}" --t-sampling late --default-steps 25 --stage semantic --steps 1200 \
    --out runs/ckpt/a420-sem $(from runs/ckpt/a420-sem runs/ckpt/a420-obst)

plmd evaluate --data runs/data-h60 --checkpoint runs/ckpt/a420-sem --oneshot runs/ckpt/a420-oneshot \
    --split val --out runs/eval-a420
