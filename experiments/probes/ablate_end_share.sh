#!/usr/bin/env bash
# Longer late-end fine-tunes and the share of each batch at t = T (issue 11), after
# experiments/probes/ablate_finetune.sh (whose late-end arm, runs/ckpt/ft-lateend, both arms start from):
#   lateend-long  --end-share 0.25: 3,000 more obstacle steps, then 2,000 semantic (kept as
#                 runs/ckpt/ft-lateend-long-s2000), then on to 4,000 semantic steps
#   end50         --end-share 0.5: the same 3,000 obstacle + 2,000 semantic steps (runs/ckpt/obst-end50:
#                 it began as an obstacle-only arm)
#   end75         --end-share 0.75: the same 3,000 obstacle + 2,000 semantic steps (runs/ckpt/obst-end75)
#   end75-more    from end75, 3,000 more obstacle steps at 0.75, its semantic net unchanged (2 threads)
# After the obstacle stage each arm is copied (obst-lateend-long, obst-end50-obstonly,
# obst-end75-obstonly: the semantic net still ft-lateend's), where experiments/probes/mode_confusion.py
# reads what the obstacle stage alone changed.
# Learning rate is constant and resume is exact, so 2,000 then on to 4,000 equals 4,000 at once.
# Each arm ran on one thread beside the other; every step resumes where it stopped when rerun.
set -euo pipefail
cd "$(dirname "$0")/../.."  # the repository root: every path below is relative to it
export PATH="$(pwd)/.venv/bin:$PATH"
COMMON=(--data runs/data-h60,runs/data-s360 --arch deep --head categorical --supervision truth --lr 5e-4
        --batch-size 8 --ckpt-every 500 --val-every 1000 --default-steps 25 --t-sampling late-end)

train_arm() {  # train_arm OUT SHARE SEMANTIC_STEPS [copy of OUT after its obstacle stage]
  local out=$1 share=$2 semantic=$3 first=(--init-from runs/ckpt/ft-lateend)
  [ -f "$out/config.json" ] && first=(--resume)
  OMP_NUM_THREADS=1 plmd train "${COMMON[@]}" --end-share "$share" "${first[@]}" --out "$out" --stage obstacle --steps 3000
  if [ -n "${4:-}" ] && [ ! -d "$4" ]; then cp -r "$out" "$4"; fi
  if [ "$semantic" -gt 0 ]; then
    OMP_NUM_THREADS=1 plmd train "${COMMON[@]}" --end-share "$share" --out "$out" --stage semantic --steps "$semantic" --resume
  fi
}
evaluate() {  # evaluate CHECKPOINT NAME
  OMP_NUM_THREADS=1 plmd evaluate --data runs/data-h60 --checkpoint "$1" --split val \
      --variants plmd,plmd_mode,free,nn_top1,chance --out "runs/eval-$2" > "runs/eval-$2.log" 2>&1
}

(train_arm runs/ckpt/ft-lateend-long 0.25 2000 runs/ckpt/obst-lateend-long
 [ -d runs/ckpt/ft-lateend-long-s2000 ] || cp -r runs/ckpt/ft-lateend-long runs/ckpt/ft-lateend-long-s2000
 train_arm runs/ckpt/ft-lateend-long 0.25 4000) > runs/ft-lateend-long.log 2>&1 &
(train_arm runs/ckpt/obst-end50 0.5 2000 runs/ckpt/obst-end50-obstonly
 train_arm runs/ckpt/obst-end75 0.75 2000 runs/ckpt/obst-end75-obstonly) > runs/end50.log 2>&1
evaluate runs/ckpt/obst-end50 end50
evaluate runs/ckpt/obst-end75 end75
[ -f runs/ckpt/obst-end75-more/config.json ] && more=(--resume) || more=(--init-from runs/ckpt/obst-end75)
OMP_NUM_THREADS=2 plmd train "${COMMON[@]}" --end-share 0.75 "${more[@]}" --out runs/ckpt/obst-end75-more \
    --stage obstacle --steps 3000 > runs/obst-end75-more.log 2>&1
evaluate runs/ckpt/obst-end75-more end75-more
wait
evaluate runs/ckpt/ft-lateend-long-s2000 lateend-long-s2000 &
evaluate runs/ckpt/ft-lateend-long lateend-long
wait
.venv/bin/python experiments/probes/mode_confusion.py --data runs/data-h60 --threads 2 \
    --checkpoints runs/ckpt/ft-lateend,runs/ckpt/obst-lateend-long,runs/ckpt/obst-end50-obstonly,runs/ckpt/obst-end75-obstonly,runs/ckpt/ft-lateend-long-s2000,runs/ckpt/obst-end50,runs/ckpt/obst-end75,runs/ckpt/obst-end75-more,runs/ckpt/ft-lateend-long \
    > runs/mode_confusion_end_share.json
