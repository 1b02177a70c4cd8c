#!/usr/bin/env bash
# The main job on the embedded default, end to end (`make demo` runs this inside .venv):
# houses -> exploration dataset -> completion with the shipped model -> goal localization ->
# evaluation against baselines. About 30 s on 2 CPU cores (measured 29 s with the deep default model).
set -euo pipefail
OUT=${PLMD_DEMO_OUT:-runs/demo}
CKPT=${PLMD_CHECKPOINT:-checkpoints/plmd-deep-h420}
mkdir -p "$OUT"
step() { printf '\n== %s\n' "$*" >&2; }

step "palettes"
plmd palette show plmd --out "$OUT/legend.png" --json >/dev/null
plmd palette list

step "1. procedural houses (seeds the shipped model never saw) and their true top-down maps"
plmd scenes generate --count 3 --seed 1000 --out "$OUT/houses"
plmd scenes show "$OUT/houses/house-001000.json" --out "$OUT/house-001000.png" --rooms

step "2. frontier exploration + semantic mapping -> label-map pairs"
plmd collect --scene-dir "$OUT/houses" --out "$OUT/data" --steps 300 --every 50 --workers 2 --val-fraction 0.34

step "3. complete a partial map from the held-out house with the shipped checkpoint"
INPUT=$(python -c "
import json, sys
recs = [json.loads(l) for l in open('$OUT/data/manifest.jsonl')]
val = [r for r in recs if r['split'] == 'val'] or recs
print('$OUT/data/' + sorted(val, key=lambda r: r['step'])[len(val) // 2]['input'])")
cp "$INPUT" "$OUT/partial.png"
plmd complete "$OUT/partial.png" --out "$OUT/completed.png" --checkpoint "$CKPT" --steps 50 --vector "$OUT/completed_LP.npz"

step "4. where is a bed? (HDBSCAN clusters on the completed map)"
plmd localize "$OUT/completed.png" --goal bed --overlay "$OUT/goal_overlay.png"

step "5. map quality on the held-out house against the baselines"
rm -rf "$OUT/eval"  # a fresh score each run: a folder left by another plmd version would be refused
plmd evaluate --data "$OUT/data" --checkpoint "$CKPT" --split val --limit 6 --steps 25 --out "$OUT/eval"

step "6. ObjectNav on held-out houses with and without the plug-in, paired episode by episode"
rm -rf "$OUT/nav"
plmd navigate --task on --strategy fbe --num-episodes 3 --max-steps 200 --out "$OUT/nav/fbe" --json >/dev/null
plmd navigate --task on --strategy fbe --plmd "$CKPT" --num-episodes 3 --max-steps 200 --out "$OUT/nav/fbe-plmd" --json >/dev/null
plmd report gain --runs "$OUT/nav" --checkpoint "$CKPT"

echo "demo outputs in $OUT: house-001000.png, partial.png, completed.png, goal_overlay.png, eval/grid.png, nav/" >&2
