#!/usr/bin/env bash
# Copy the records behind the README's tables from runs/ into results/ (committed), so that
#   plmd report main --runs results      (and every other table)
# reproduces the README on a fresh clone. Only those records travel: the navigation runs
# (run.json, episodes.jsonl, summary.json and the episode file), the evaluations the map-quality
# tables read (EVALS, default: eval-default and eval-oracles; evaluation.json without its per-pair
# list, which scripts/archive_experiment.py folds into the aggregates the tables read, and grid.png) and the
# product's benchmarks (benchmark.json, and train_speed.json, which plmd report does not read).
# Any other record is an experiment: archive it with
#   .venv/bin/python scripts/archive_experiment.py runs/NAME experiments/NAME
# and add its line to experiments/README.md. results/ should stay under 5 MB.
set -euo pipefail
SRC=${1:-runs}; DST=${2:-results}
EVALS=${EVALS:-"eval-default eval-oracles"}
copy() { mkdir -p "$DST/$2"; for f in "${@:3}"; do [[ -f $SRC/$1/$f ]] && cp "$SRC/$1/$f" "$DST/$2/"; done; true; }
for d in "$SRC"/nav/*/; do
  n=$(basename "$d"); [[ -f $d/run.json ]] || continue
  copy "nav/$n" "nav/$n" run.json episodes.jsonl summary.json episodes.json.gz
done
for n in $EVALS; do
  [[ -f $SRC/$n/evaluation.json ]] || continue
  "${PYTHON:-.venv/bin/python}" "$(dirname "$0")/archive_experiment.py" "$SRC/$n" "$DST/$n" \
    --only evaluation.json grid.png >/dev/null
done
for d in "$SRC"/bench-*/; do
  [[ -d $d ]] || continue; n=$(basename "$d")
  copy "$n" "$n" benchmark.json train_speed.json
done
du -sh "$DST"
