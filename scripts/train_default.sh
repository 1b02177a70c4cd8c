#!/usr/bin/env bash
# How the shipped checkpoint and the oneshot baseline are made, from nothing (2 CPU cores).
# Each step resumes where it stopped when rerun; see checkpoints/*/MODEL_CARD.md for the numbers.
set -euo pipefail
export PATH="$(pwd)/.venv/bin:$PATH"

# 1. Data: 420 procedural houses explored with FBE (500 steps, a snapshot every 25, two views each).
#    Houses 0-59 split 48 train / 12 val (the held-out houses every number is measured on);
#    houses 60-419 are all training houses.
plmd collect --scenes 60 --seed 0 --out runs/data-h60 --augment 2 --workers 2
plmd collect --scenes 360 --seed 60 --out runs/data-s360 --augment 2 --val-fraction 0 --workers 2
DATA=runs/data-h60,runs/data-s360

resume() { [ -f "$1/config.json" ] && echo --resume || true; }  # continue a folder's run, or start it
from() { [ -f "$1/config.json" ] && echo --resume || echo --init-from "$2"; }  # continue, or fine-tune $2

# 2. PLMD: the obstacle network, then the SPADE-conditioned semantic network. (The shipped obstacle
#    network saw its first 6,500 steps on runs/data-h60 alone, while runs/data-s360 was still being
#    collected, then 4,500 on both; this script gives it both from the start.)
SHARED=(--data "$DATA" --arch deep --head categorical --supervision truth --lr 5e-4 --batch-size 8
        --ckpt-every 500 --val-every 1000)
PLMD=("${SHARED[@]}" --t-sampling late --default-steps 25 --out runs/ckpt/plmd-deep)
OBSTACLE_STEPS=${OBSTACLE_STEPS:-11000}; SEMANTIC_STEPS=${SEMANTIC_STEPS:-9000}
OMP_NUM_THREADS=1 plmd train "${PLMD[@]}" --stage obstacle --steps "$OBSTACLE_STEPS" $(resume runs/ckpt/plmd-deep)
OMP_NUM_THREADS=1 plmd train "${PLMD[@]}" --stage semantic --steps "$SEMANTIC_STEPS" --resume

# 2b. An obstacle-only fine-tune with most of each batch at t = T (where an unseen cell has no signal
#     and a completion is decided), on houses 0-179 (runs/data-s120 holds the first 120 houses of
#     runs/data-s360: the same seeds, so the same explorations). Semantic network unchanged.
plmd collect --scenes 120 --seed 60 --out runs/data-s120 --augment 2 --val-fraction 0 --workers 2
FINETUNE_STEPS=${FINETUNE_STEPS:-9000}   # fp32, 2 threads, a 2-core AMD EPYC: ~0.6 s per step, 90 min
# "${SHARED[@]:2}": the shared flags without their --data. Rerunning resumes; the same steps give the same bits.
FINETUNE=(--data runs/data-h60,runs/data-s120 "${SHARED[@]:2}" --t-sampling late-end --end-share 0.75
          --default-steps 25 --stage obstacle --steps "$FINETUNE_STEPS" --out runs/ckpt/plmd-deep-obst75)
OMP_NUM_THREADS=2 plmd train "${FINETUNE[@]}" $(from runs/ckpt/plmd-deep-obst75 runs/ckpt/plmd-deep)

# 3. The learned baseline: same data, same net, the same number of updates as both PLMD stages together.
OMP_NUM_THREADS=1 plmd train --variant oneshot "${SHARED[@]}" --out runs/ckpt/oneshot-deep \
    --steps "$(( OBSTACLE_STEPS + SEMANTIC_STEPS ))" $(resume runs/ckpt/oneshot-deep)

# 3b. Anneal both models (2026-12-22): a short run at a learning rate cosine-decayed from 2e-4 to 0,
#     EMA 0.995 (so that the saved weights are the settled ones, not an average reaching back to the
#     start), on houses 0-179: PLMD's obstacle network on its own (one thread, beside the oneshot),
#     then its semantic network on the annealed obstacle network (two threads). All runs before
#     used a constant 5e-4. ~1.1 s per step on one EPYC thread beside the other run; the semantic
#     stage 1.0 s on two threads.
ANNEAL=(--data runs/data-h60,runs/data-s120 "${SHARED[@]:2}" --lr 2e-4 --lr-decay cosine --ema-decay 0.995
        --ckpt-every 250 --val-every 500)   # later flags win: --lr and --ckpt-every override SHARED's
OMP_NUM_THREADS=1 plmd train "${ANNEAL[@]}" --t-sampling late-end --end-share 0.75 --default-steps 25 \
    --stage obstacle --steps 1500 --out runs/ckpt/anneal-obst $(from runs/ckpt/anneal-obst runs/ckpt/plmd-deep-obst75) &
OMP_NUM_THREADS=1 plmd train "${ANNEAL[@]}" --variant oneshot --steps 1500 \
    --out runs/ckpt/anneal-oneshot $(from runs/ckpt/anneal-oneshot runs/ckpt/oneshot-deep) &
wait
OMP_NUM_THREADS=2 plmd train "${ANNEAL[@]}" --t-sampling late --default-steps 25 --stage semantic --steps 1200 \
    --out runs/ckpt/anneal-sem $(from runs/ckpt/anneal-sem runs/ckpt/anneal-obst)

# 4. Ship the EMA weights and config (the optimizer state stays in runs/; loading does not need it).
for pair in anneal-sem:plmd-deep-h420 anneal-oneshot:oneshot-deep-h420; do
  mkdir -p "checkpoints/${pair#*:}"
  cp "runs/ckpt/${pair%%:*}"/{config.json,model.safetensors} "checkpoints/${pair#*:}/"
done

# 5. Every number in the README's map-quality table: all val pairs of the 12 held-out houses, every
#    baseline, one run, and the layout oracles' rows; then the same model at T = 100 steps (first
#    120 pairs) and as a vote of 5 samples (first 60), two experiments (experiments/README.md).
EVAL=(--data runs/data-h60 --checkpoint checkpoints/plmd-deep-h420 --split val)
plmd evaluate "${EVAL[@]}" --oneshot checkpoints/oneshot-deep-h420 --out runs/eval-default
plmd evaluate --data runs/data-h60 --split val --variants chance,layout_oracle,walls_oracle --out runs/eval-oracles
plmd evaluate "${EVAL[@]}" --variants plmd,plmd_mode --steps 100 --limit 120 --out runs/eval-t100
plmd evaluate "${EVAL[@]}" --variants plmd,plmd_mode --samples 5 --limit 60 --out runs/eval-k5
for n in eval-t100 eval-k5; do python scripts/archive_experiment.py "runs/$n" "experiments/$n" > /dev/null; done

# 6. Navigation with and without the shipped model (50 held-out episodes per task), then copy the
#    records into results/ for `plmd report ... --runs results`.
N=50 scripts/nav_table.sh
N=50 scripts/nav_table.sh ablations
scripts/publish_results.sh
