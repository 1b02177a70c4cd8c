#!/usr/bin/env bash
# The README's navigation table: each strategy with and without PLMD on the first N of 50 held-out
# episodes per task (houses 5000-5019, never seen in training), then `plmd report main`.
# Every run resumes, and every strategy of a task runs the same episode file.
#   scripts/nav_table.sh            everything
#   scripts/nav_table.sh base       only the runs without PLMD (they need no checkpoint)
#   scripts/nav_table.sh plmd       only the PLMD-assisted runs
#   scripts/nav_table.sh ablations  the ablations of `plmd report ablations` (ObjectNav, prior + PLMD)
#   scripts/nav_table.sh shipped    the shipped plug-in (first-step belief, frontier values) beside them
# The "+ PLMD" rows of the paper's tables are the paper's plug-in (a goal candidate from the full
# chain, Diffuse@[100, 50]), so they name it: a bare --plmd is the shipped plug-in since it measured
# better (scripts/nav_large.sh, `plmd report gain`).
set -euo pipefail
export PATH="$(pwd)/.venv/bin:$PATH" OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
N=${N:-50}; SEED=${SEED:-1}; CKPT=${CKPT:-}   # CKPT empty: the shipped checkpoint
PAPER="--plmd-goal candidate --plmd-belief chain"
WHICH=${1:-all}
EP=runs/nav/episodes
for t in on iin mron; do   # one episode file per task, written once
  [[ -f $EP/$t/episodes.json.gz ]] || plmd navigate --task $t --num-episodes 50 --seed "$SEED" --episodes-only --out $EP/$t
done
nav() { local t=$1; shift; plmd navigate --task "$t" --episodes $EP/$t/episodes.json.gz --num-episodes "$N" --seed "$SEED" "$@"; }
if [[ $WHICH == shipped ]]; then
  nav on --strategy fbe --plmd $CKPT --out runs/nav/on-fbe-plmd-shipped
  nav on --strategy prior --plmd $CKPT --out runs/nav/on-prior-plmd-shipped
  nav iin --strategy iin --plmd $CKPT --out runs/nav/iin-iin-plmd-shipped
  nav mron --strategy mcoconav --plmd $CKPT --out runs/nav/mron-mcoconav-plmd-shipped
  plmd report gain --runs runs/nav
  exit 0
fi
if [[ $WHICH != plmd ]]; then
  for s in fbe prior oracle-map; do nav on --strategy $s --out runs/nav/on-$s; done
  for s in iin oracle-map; do nav iin --strategy $s --out runs/nav/iin-$s; done
  for s in mcoconav oracle-map; do nav mron --strategy $s --out runs/nav/mron-$s; done
fi
if [[ $WHICH == ablations ]]; then
  # beside runs/nav, not in it: no README table reads them, so publish_results.sh leaves them out
  # (their records: experiments/nav-small-ablations/)
  nav on --strategy prior --plmd $CKPT $PAPER --no-clustering --out runs/nav-ablations/on-prior-plmd-noclustering
  nav on --strategy prior --plmd $CKPT $PAPER --image-replacement --out runs/nav-ablations/on-prior-plmd-imagereplacement
  nav on --strategy prior --plmd $CKPT $PAPER --diffuse-steps 100 --out runs/nav-ablations/on-prior-plmd-T100
  plmd report ablations --runs runs
  exit 0
fi
if [[ $WHICH != base ]]; then
  nav on --strategy fbe --plmd $CKPT $PAPER --out runs/nav/on-fbe-plmd
  nav iin --strategy iin --plmd $CKPT $PAPER --out runs/nav/iin-iin-plmd
  nav mron --strategy mcoconav --plmd $CKPT $PAPER --out runs/nav/mron-mcoconav-plmd
  nav on --strategy prior --plmd $CKPT $PAPER --out runs/nav/on-prior-plmd
fi
plmd report main --runs runs/nav
