#!/usr/bin/env bash
# Train on your own maps (docs/own-maps.md): a folder of SemExp / PONI top-down maps (.npy / .npz,
# or any scene plmd loads) -> a dataset -> a fine-tune of the shipped model (and, if asked, the
# same training from scratch) -> every model scored on the same held-out maps -> navigation on the
# held-out maps with the fine-tuned model and without PLMD -> the report tables.
#
#   scripts/own_maps.sh MAPS_DIR OUT
#   SPLIT_FILE=val_scenes.txt FROM_SCRATCH=1 scripts/own_maps.sh maps/ runs/own
#
# Rerunning resumes: every plmd command below resumes in its --out folder, and a finished step
# returns at once. Knobs (environment variables) and their defaults:
#   EXPLORER=fbe        fbe (rendered frontier exploration, ~14 s per 500-step house on one core) or
#                       paths2d (PONI-style 2-D walks, ~15x faster, true labels)
#   COLLECT_STEPS=500 EVERY=25 AUGMENT=2   exploration steps, snapshot interval, views per snapshot
#   MIN_PIXELS=100      drop pairs whose input shows fewer pixels
#   SPLIT_FILE=         text file naming the held-out (val) maps, one stem per line; else
#   VAL_FRACTION=0.2    this share of the maps is held out
#   LAYOUT= METRES_PER_PIXEL=   only for maps whose layout / cell size plmd cannot detect
#   CKPT=               the model to fine-tune and compare against (default: the shipped
#                       plmd-deep-h420, found as plmd finds it); its resolution, net and sampling
#                       settings are read from its config.json and used for everything below
#   ONESHOT=            the learned one-shot baseline scored beside it (default: the shipped
#                       oneshot-deep-h420 when CKPT is the shipped model; ONESHOT= skips it)
#   STEPS=1200          fine-tune steps per network (obstacle, then semantic: STAGE=all)
#   STAGE=all           or obstacle / semantic: fine-tune only that network
#   LR=2e-4             fine-tune learning rate, cosine-decayed to 0 (the shipped model's anneal)
#   FROM_SCRATCH=0      1: also train the same net from random weights, same data and STEPS, at
#   SCRATCH_LR=5e-4     this rate (the shipped recipe's from-scratch rate), into OUT/ckpt-scratch
#   BATCH=8 DEVICE=auto training batch and device
#   TRAIN_ARGS=         more `plmd train` flags for both runs (later flags win)
#   EVAL_LIMIT=         score only the first N val pairs (default: all)
#   EPISODES=50 MAX_STEPS=500 STRATEGY=fbe   ObjectNav episodes, step budget, base strategy
#   NAV_SCENES=val      navigate on the held-out maps only (val) or on every map (all)
#   ORACLE=1            also run oracle-map (plans on the true map: the gain table's upper bound)
#   NAV_DEVICE=cpu      device of the navigation plug-in
#   WORKERS=2           worker processes of collect and navigate (results do not depend on it)
#   SEED=0 REPORT_FORMAT=rich
#
# On a GPU: DEVICE=cuda NAV_DEVICE=cuda BATCH=32 STEPS=5000 WORKERS=$(nproc); training is the
# step that gains (bf16 autocast where the card has it). `plmd evaluate` always samples on the CPU,
# so on a big set cap it with EVAL_LIMIT, and collect / navigate scale with WORKERS, not the GPU.
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: [KNOB=value ...] scripts/own_maps.sh MAPS_DIR OUT   (the knobs: the comment at the top of $0)" >&2
  exit 2
fi
MAPS=$1
OUT=$2
[ -d "$MAPS" ] || { echo "own_maps.sh: $MAPS is not a folder of maps" >&2; exit 2; }

REPO=$(cd "$(dirname "$0")/.." && pwd)
[ -x "$REPO/.venv/bin/plmd" ] && export PATH="$REPO/.venv/bin:$PATH"
command -v plmd > /dev/null || { echo "own_maps.sh: plmd is not on PATH (pip install plmd)" >&2; exit 2; }
# The Python plmd runs on (for reading config.json and finding the shipped checkpoint).
PY=$(dirname "$(command -v plmd)")/python
[ -x "$PY" ] || PY=python3

EXPLORER=${EXPLORER:-fbe}; COLLECT_STEPS=${COLLECT_STEPS:-500}; EVERY=${EVERY:-25}; AUGMENT=${AUGMENT:-2}; MIN_PIXELS=${MIN_PIXELS:-100}
SPLIT_FILE=${SPLIT_FILE:-}; VAL_FRACTION=${VAL_FRACTION:-0.2}; LAYOUT=${LAYOUT:-}; METRES_PER_PIXEL=${METRES_PER_PIXEL:-}
STEPS=${STEPS:-1200}; STAGE=${STAGE:-all}; LR=${LR:-2e-4}; FROM_SCRATCH=${FROM_SCRATCH:-0}; SCRATCH_LR=${SCRATCH_LR:-5e-4}
BATCH=${BATCH:-8}; DEVICE=${DEVICE:-auto}; TRAIN_ARGS=${TRAIN_ARGS:-}; EVAL_LIMIT=${EVAL_LIMIT:-}
EPISODES=${EPISODES:-50}; MAX_STEPS=${MAX_STEPS:-500}; STRATEGY=${STRATEGY:-fbe}; NAV_SCENES=${NAV_SCENES:-val}
ORACLE=${ORACLE:-1}; NAV_DEVICE=${NAV_DEVICE:-cpu}; WORKERS=${WORKERS:-2}; SEED=${SEED:-0}; REPORT_FORMAT=${REPORT_FORMAT:-rich}
case $EXPLORER in fbe|paths2d) ;; *) echo "own_maps.sh: EXPLORER must be fbe or paths2d" >&2; exit 2;; esac
case $NAV_SCENES in val|all) ;; *) echo "own_maps.sh: NAV_SCENES must be val or all" >&2; exit 2;; esac

if [ -z "${CKPT:-}" ]; then
  CKPT=$("$PY" -c 'from plmd_cli.diffusion.config import default_checkpoint_dir as d; print(d())')
  [ -n "${ONESHOT+set}" ] || ONESHOT=$(dirname "$CKPT")/oneshot-deep-h420
  [ -d "$ONESHOT" ] || ONESHOT=
fi
ONESHOT=${ONESHOT:-}
[ -f "$CKPT/config.json" ] || { echo "own_maps.sh: CKPT=$CKPT is not a checkpoint folder (no config.json)" >&2; exit 2; }

# The fine-tune must build the same networks as CKPT (plmd train --init-from refuses otherwise):
# read them from its config.json, and collect at its resolution.
read -r RES MODEL_FLAGS < <("$PY" "$REPO/scripts/model_flags.py" "$CKPT/config.json")
[ -n "${RES:-}" ] || { echo "own_maps.sh: could not read the model settings from $CKPT/config.json" >&2; exit 2; }

STEP=0
TOTAL=$((6 + (FROM_SCRATCH == 1 ? 2 : 0)))
T0=$SECONDS
banner() { STEP=$((STEP + 1)); STEP_T=$SECONDS; echo; echo "==> [$STEP/$TOTAL] $*"; }
took() { local s=$((SECONDS - STEP_T)); echo "<== [$STEP/$TOTAL] done in $((s / 60)) min $((s % 60)) s"; }
# Continue a training folder, or start it (from $2's weights when $2 is given).
start_or_resume() { if [ -f "$1/config.json" ]; then echo --resume; elif [ -n "${2:-}" ]; then echo --init-from "$2"; fi; }
# A training folder resumes only with the STEPS it was started with: a finished network is not
# trained further, and the evaluations and navigation runs of the old weights would no longer match.
same_steps() {
  [ -f "$1/config.json" ] || return 0
  local was
  was=$("$PY" -c 'import json, sys; print(json.load(open(sys.argv[1]))["training"]["train_config"]["steps"])' "$1/config.json")
  [ "$was" = "$STEPS" ] && return 0
  echo "own_maps.sh: $1 was trained with STEPS=$was, not $STEPS; rerun with STEPS=$was, or use another OUT" \
       "(copy OUT/data into it to keep the collected pairs)" >&2
  exit 2
}

same_steps "$OUT/ckpt-ft"
[ "$FROM_SCRATCH" = 1 ] && same_steps "$OUT/ckpt-scratch"
mkdir -p "$OUT"
DATA=$OUT/data

# 1. Data: explore every map from a random start, a snapshot every EVERY steps; splits by map.
banner "collect: $MAPS -> $DATA ($EXPLORER, $COLLECT_STEPS steps, ${RES} px)"
SPLIT=(--val-fraction "$VAL_FRACTION")
[ -n "$SPLIT_FILE" ] && SPLIT=(--split-file "$SPLIT_FILE")
EXTRA=()
[ -n "$LAYOUT" ] && EXTRA+=(--layout "$LAYOUT")
[ -n "$METRES_PER_PIXEL" ] && EXTRA+=(--metres-per-pixel "$METRES_PER_PIXEL")
plmd collect --scene-dir "$MAPS" --out "$DATA" "${SPLIT[@]}" "${EXTRA[@]}" --explorer "$EXPLORER" \
  --steps "$COLLECT_STEPS" --every "$EVERY" --augment "$AUGMENT" --min-pixels "$MIN_PIXELS" --resolution "$RES" --workers "$WORKERS" --seed "$SEED"
took

# 2. Fine-tune: CKPT's weights, a fresh optimiser, both networks (STAGE=all) on the new maps.
#    A GPU: DEVICE=cuda, BATCH=32, STEPS=5000 (the steps per network, whatever the batch).
# shellcheck disable=SC2086  # MODEL_FLAGS and TRAIN_ARGS are word lists
TRAIN=(--data "$DATA" --supervision truth --t-sampling late --stage "$STAGE" --steps "$STEPS" --batch-size "$BATCH"
       --lr-decay cosine --ema-decay 0.995 --device "$DEVICE" --seed "$SEED" $MODEL_FLAGS)
banner "fine-tune: $CKPT -> $OUT/ckpt-ft ($STEPS steps per network, batch $BATCH, lr $LR)"
# shellcheck disable=SC2046,SC2086
plmd train "${TRAIN[@]}" --lr "$LR" --out "$OUT/ckpt-ft" $TRAIN_ARGS $(start_or_resume "$OUT/ckpt-ft" "$CKPT")
took

# 2b. The same training from random weights: what the shipped weights are worth on these maps.
if [ "$FROM_SCRATCH" = 1 ]; then
  banner "from scratch: -> $OUT/ckpt-scratch ($STEPS steps per network, lr $SCRATCH_LR)"
  # shellcheck disable=SC2046,SC2086
  plmd train "${TRAIN[@]}" --stage all --lr "$SCRATCH_LR" --out "$OUT/ckpt-scratch" $TRAIN_ARGS $(start_or_resume "$OUT/ckpt-scratch")
  took
fi

# 3. Map quality on the held-out maps: every model on the same val pairs with the same noise
#    (each pair's own seed), at its own default sampling steps, against the maps' true layout, as
#    the README's table (`plmd evaluate --data D --checkpoint C --split val`); the baselines
#    (free-fill, retrieval, chance, the one-shot net) are scored once, beside CKPT.
EVAL=(--data "$DATA" --split val --seed "$SEED")
[ -n "$EVAL_LIMIT" ] && EVAL+=(--limit "$EVAL_LIMIT")
banner "evaluate CKPT ($CKPT) and the baselines -> $OUT/eval-shipped"
BASE=()
[ -n "$ONESHOT" ] && BASE=(--oneshot "$ONESHOT")
plmd evaluate "${EVAL[@]}" --checkpoint "$CKPT" "${BASE[@]}" --out "$OUT/eval-shipped"
took
banner "evaluate the fine-tune -> $OUT/eval-ft"
plmd evaluate "${EVAL[@]}" --checkpoint "$OUT/ckpt-ft" --variants plmd,plmd_mode --out "$OUT/eval-ft"
took
if [ "$FROM_SCRATCH" = 1 ]; then
  banner "evaluate the scratch model -> $OUT/eval-scratch"
  plmd evaluate "${EVAL[@]}" --checkpoint "$OUT/ckpt-scratch" --variants plmd,plmd_mode --out "$OUT/eval-scratch"
  took
fi

# 4. Navigation: ObjectNav episodes on the held-out maps (NAV_SCENES=val; a folder of links to
#    them), one episode file for every run so that `plmd report gain` pairs them episode by episode.
banner "navigate: $EPISODES ObjectNav episodes, $STRATEGY alone and with the fine-tune (--plmd $OUT/ckpt-ft)"
NAV_MAPS=$MAPS
if [ "$NAV_SCENES" = val ]; then
  NAV_MAPS=$OUT/maps-val
  "$PY" - "$DATA/dataset.json" "$MAPS" "$NAV_MAPS" <<'EOF'
import json, os, sys
from pathlib import Path
scenes, maps, dest = json.load(open(sys.argv[1]))["scenes"], Path(sys.argv[2]).resolve(), Path(sys.argv[3])
val = {n for n, split in scenes.items() if split == "val"}
if not val:
    sys.exit(f"own_maps.sh: {sys.argv[1]} has no val maps to navigate on; set SPLIT_FILE or VAL_FRACTION, or NAV_SCENES=all")
dest.mkdir(parents=True, exist_ok=True)
for p in sorted(maps.iterdir()):  # collect's scene names: the entry's name up to its first dot
    link = dest / p.name
    if p.name.split(".")[0] in val and not link.exists():
        os.symlink(p, link)
EOF
fi
plmd navigate --task on --scene-dir "$NAV_MAPS" --num-episodes "$EPISODES" --seed "$SEED" --episodes-only --out "$OUT/nav-episodes"
NAV=(--task on --episodes "$OUT/nav-episodes/episodes.json.gz" --num-episodes "$EPISODES" --scene-dir "$NAV_MAPS"
     --max-steps "$MAX_STEPS" --workers "$WORKERS" --seed "$SEED")
plmd navigate "${NAV[@]}" --strategy "$STRATEGY" --out "$OUT/nav-$STRATEGY"
plmd navigate "${NAV[@]}" --strategy "$STRATEGY" --plmd "$OUT/ckpt-ft" --device "$NAV_DEVICE" --out "$OUT/nav-$STRATEGY-plmd-ft"
if [ "$ORACLE" = 1 ]; then
  plmd navigate "${NAV[@]}" --strategy oracle-map --out "$OUT/nav-oracle-map"
fi
took

# 5. The tables: the fine-tune against the baselines, every model paired with CKPT, what the plug-in buys.
banner "report"
plmd report quality --runs "$OUT" --checkpoint "$OUT/ckpt-ft" -f "$REPORT_FORMAT"
echo
# Every PLMD model on the same val pairs, paired with free-fill, chance and CKPT (bootstrap over houses).
plmd report transfer --runs "$OUT" --checkpoint "$CKPT" -f "$REPORT_FORMAT"
echo
plmd report gain --runs "$OUT" -f "$REPORT_FORMAT"
took
echo "own_maps.sh: all steps done in $(((SECONDS - T0) / 60)) min $(((SECONDS - T0) % 60)) s; records in $OUT"
