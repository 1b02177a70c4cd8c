#!/usr/bin/env bash
# The broader world (issue 31): fine-tune the shipped model on houses closer to real floors, and
# measure it and the shipped model on three held-out sets no training run saw:
#   today's held-out houses   runs/data-h60's 12 val houses (the README's map-quality table)
#   a held-out family         12 `loft` houses (seeds 9000-9011; every public wall open, half the
#                             annex rooms merged, clutter denser than any training family)
#   re-imported exports       the same 12 val houses exported as SemExp maps (`plmd scenes export`:
#                             floor eroded by the agent radius, 5 % speckle), rebuilt into scenes
#                             and explored as a user's own maps would be (`collect --scene-dir`)
# Training data: the default family's training houses (runs/data-h60's 48) + 60 `varied` houses
# (seeds 8000-8059) + 40 `apartment` houses (seeds 8500-8539); `plmd scenes families` lists them.
# Every step resumes when rerun (each plmd command resumes in its --out folder).
#   scripts/train_broad.sh            everything
#   STEPS=1200 WORKERS=1 scripts/train_broad.sh
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
cd "$REPO"
export PATH="$REPO/.venv/bin:$PATH" OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
WORKERS=${WORKERS:-1}; STEPS=${STEPS:-1200}; LR=${LR:-2e-4}
CKPT=${CKPT:-checkpoints/plmd-deep-h420}; OUT=${OUT:-runs/ckpt/broad-ft}
PY=$(dirname "$(command -v plmd)")/python

# 1. Training data (two views per snapshot, as the shipped model's) and the held-out sets (one
#    view, a snapshot every 50 steps: ~10 pairs per house, each house's exploration still whole).
plmd collect --scenes 60 --seed 0 --out runs/data-h60 --augment 2 --workers "$WORKERS"
plmd collect --family varied --scenes 60 --seed 8000 --out runs/data-varied --augment 2 --val-fraction 0 --workers "$WORKERS"
plmd collect --family apartment --scenes 40 --seed 8500 --out runs/data-apartment --augment 2 --val-fraction 0 --workers "$WORKERS"
HELD=(--augment 1 --every 50 --workers "$WORKERS")
# A split file naming every scene of a set holds it out whole (--val-fraction must stay below 1).
"$PY" - runs/data-h60/dataset.json runs/maps-h60-val runs/heldout <<'EOF'
import json, subprocess, sys
from pathlib import Path
val = sorted(n for n, s in json.load(open(sys.argv[1]))["scenes"].items() if s == "val")
maps = Path(sys.argv[2]); maps.mkdir(parents=True, exist_ok=True)
for name in val:  # house-000012 -> procedural seed 12, exported once
    out = maps / f"{name}.npy"
    if not out.exists():
        house = maps / f"{name}.json"
        subprocess.run(["plmd", "scenes", "generate", "--out", str(maps / ".houses"), "--count", "1",
                        "--seed", str(int(name.split("-")[-1]))], check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["plmd", "scenes", "export", str(maps / ".houses" / f"{name}.json"), "--layout", "semexp16",
                        "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
Path(sys.argv[3] + "-h60.txt").write_text("\n".join(val) + "\n")
Path(sys.argv[3] + "-loft.txt").write_text("\n".join(f"house-loft-{s:06d}" for s in range(9000, 9012)) + "\n")
EOF
plmd collect --family loft --scenes 12 --seed 9000 --out runs/data-loft --split-file runs/heldout-loft.txt "${HELD[@]}"
plmd collect --scene-dir runs/maps-h60-val --out runs/data-h60-exported --split-file runs/heldout-h60.txt "${HELD[@]}"

# 2. Fine-tune both networks from the shipped weights (a fresh optimiser, the anneal's rate and EMA).
read -r _ MODEL_FLAGS < <("$PY" scripts/model_flags.py "$CKPT/config.json")
START=(--init-from "$CKPT"); [ -f "$OUT/config.json" ] && START=(--resume)
# shellcheck disable=SC2086  # MODEL_FLAGS is a word list
plmd train --data runs/data-h60,runs/data-varied,runs/data-apartment --supervision truth --t-sampling late \
  --stage all --steps "$STEPS" --batch-size 8 --lr "$LR" --lr-decay cosine --ema-decay 0.995 --seed 0 \
  --ckpt-every 200 --val-every 600 $MODEL_FLAGS --out "$OUT" "${START[@]}"

# 3. Both models on the three held-out sets: the same pairs, the same noise per pair (today's
#    collect of runs/data-h60 does not reproduce the pairs results/eval-default was scored on, so the
#    shipped model is scored again on them; PLMD rows only there, the baselines are in the others).
plmd evaluate --data runs/data-h60 --split val --checkpoint "$CKPT" --variants plmd,plmd_mode,free,chance --out runs/eval-shipped-h60
# (The held-out sets have no training pairs of their own, so no retrieval baseline there.)
for set in loft h60-exported; do
  plmd evaluate --data "runs/data-$set" --split val --checkpoint "$CKPT" --oneshot checkpoints/oneshot-deep-h420 \
    --variants plmd,plmd_mode,oneshot,unknown,free,chance --out "runs/eval-shipped-$set"
  plmd evaluate --data "runs/data-$set" --split val --checkpoint "$OUT" --variants plmd,plmd_mode --out "runs/eval-broad-$set"
done
plmd evaluate --data runs/data-h60 --split val --checkpoint "$OUT" --variants plmd,plmd_mode --out runs/eval-broad-h60
echo "train_broad.sh: done; the tables: plmd report quality --runs runs (see docs/evaluate.md)"
