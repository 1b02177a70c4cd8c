#!/usr/bin/env bash
# Copy the records behind the README's tables from runs/ into results/ (committed), so that
#   plmd report main --runs results      (and every other table)
# reproduces the README on a fresh clone. Only the small record files travel: navigation run.json,
# episodes.jsonl, summary.json and the episode file; evaluation.json and grid.png; benchmark.json
# (and train_speed.json, which plmd report does not read).
set -euo pipefail
SRC=${1:-runs}; DST=${2:-results}
copy() { mkdir -p "$DST/$2"; for f in "${@:3}"; do [[ -f $SRC/$1/$f ]] && cp "$SRC/$1/$f" "$DST/$2/"; done; true; }
for d in "$SRC"/nav/*/; do
  n=$(basename "$d"); [[ -f $d/run.json ]] || continue
  copy "nav/$n" "nav/$n" run.json episodes.jsonl summary.json episodes.json.gz
done
for d in "$SRC"/eval-*/ "$SRC"/bench-*/; do
  [[ -d $d ]] || continue; n=$(basename "$d")
  copy "$n" "$n" evaluation.json grid.png benchmark.json train_speed.json
done
du -sh "$DST"
