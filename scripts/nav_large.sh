#!/usr/bin/env bash
# The README's navigation-gain table on the large episode set (houses 6000-6039 of the large
# family, 150-400 m2, goals 10-40 m away and never in the start room): each strategy alone, with
# the shipped plug-in (first-step belief, frontier values), the same with the chain's belief (at the
# chain's schedule, 100,50) and with the first step at that schedule (on-*-plmd-late: belief and
# schedule apart), with the paper's plug-in (chain, goal candidate), with the one-shot baseline's
# belief, with the uniform control (the frontier rule on a belief that knows nothing: what the rule
# buys without a model), and oracle-map, all on the same committed episode files; then `plmd report
# gain`. Rows run in the order below (the ones the README needs first), each resumes where it
# stopped, and N caps the episodes per row (rerun with a larger N to extend a row: the first N
# episodes of a file are the N-episode set).
#   scripts/nav_large.sh              every row
#   ROWS="on-fbe on-fbe-plmd" scripts/nav_large.sh    only these rows
set -euo pipefail
export PATH="$(pwd)/.venv/bin:$PATH" OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
N=${N:-200}; N_MRON=${N_MRON:-$N}; N_IIN=${N_IIN:-$N}; WORKERS=${WORKERS:-2}; SEED=${SEED:-1}
OUT=${OUT:-results/nav-large}
ONESHOT=${ONESHOT:-checkpoints/oneshot-deep-h420}
PAPER=(--plmd-goal candidate --plmd-belief chain)
declare -A ROW=(
  [on-fbe]="on --strategy fbe"
  [on-fbe-plmd]="on --strategy fbe --plmd"
  [on-prior]="on --strategy prior"
  [on-prior-plmd]="on --strategy prior --plmd"
  [on-oracle-map]="on --strategy oracle-map"
  [mron-mcoconav]="mron --strategy mcoconav"
  [mron-mcoconav-plmd]="mron --strategy mcoconav --plmd"
  [mron-oracle-map]="mron --strategy oracle-map"
  [on-fbe-plmd-paper]="on --strategy fbe --plmd ${PAPER[*]}"
  [on-fbe-oneshot]="on --strategy fbe --plmd $ONESHOT"
  [on-prior-oneshot]="on --strategy prior --plmd $ONESHOT"
  [on-prior-plmd-paper]="on --strategy prior --plmd ${PAPER[*]}"
  [on-fbe-plmd-chain]="on --strategy fbe --plmd --plmd-belief chain"
  [on-prior-plmd-chain]="on --strategy prior --plmd --plmd-belief chain"
  [on-prior-plmd-late]="on --strategy prior --plmd --diffuse 100,50"
  [on-fbe-plmd-late]="on --strategy fbe --plmd --diffuse 100,50"
  [mron-mcoconav-plmd-chain]="mron --strategy mcoconav --plmd --plmd-belief chain"
  [on-prior-plmd-blend]="on --strategy prior --plmd --plmd-goal blend"
  [mron-mcoconav-plmd-paper]="mron --strategy mcoconav --plmd ${PAPER[*]}"
  [on-fbe-uniform]="on --strategy fbe --plmd --plmd-belief uniform"
  [on-prior-uniform]="on --strategy prior --plmd --plmd-belief uniform"
  [mron-mcoconav-uniform]="mron --strategy mcoconav --plmd --plmd-belief uniform"
  [iin-iin]="iin --strategy iin"
  [iin-iin-plmd]="iin --strategy iin --plmd"
  [iin-iin-plmd-chain]="iin --strategy iin --plmd --plmd-belief chain"
  [iin-iin-plmd-paper]="iin --strategy iin --plmd ${PAPER[*]}"
  [iin-iin-uniform]="iin --strategy iin --plmd --plmd-belief uniform"
  [iin-oracle-map]="iin --strategy oracle-map"
)
ORDER="on-fbe on-fbe-plmd on-prior on-prior-plmd on-oracle-map mron-mcoconav mron-mcoconav-plmd mron-oracle-map
       on-fbe-oneshot on-fbe-plmd-paper mron-mcoconav-uniform on-prior-uniform on-fbe-uniform on-prior-oneshot
       on-fbe-plmd-chain on-prior-plmd-chain mron-mcoconav-plmd-chain on-fbe-plmd-late on-prior-plmd-late
       on-prior-plmd-paper on-prior-plmd-blend mron-mcoconav-plmd-paper
       iin-iin iin-iin-plmd iin-oracle-map iin-iin-plmd-chain iin-iin-uniform iin-iin-plmd-paper"
for name in ${ROWS:-$ORDER}; do
  set -- ${ROW[$name]}
  task=$1; shift
  n=$N; [[ $task == mron ]] && n=$N_MRON; [[ $task == iin ]] && n=$N_IIN
  echo "== $name ($n episodes)" >&2
  plmd navigate --task "$task" --episodes "$OUT/episodes-$task/episodes.json.gz" --num-episodes "$n" --seed "$SEED" \
    --workers "$WORKERS" "$@" --out "$OUT/$name"
done
plmd report gain --runs "$OUT"
