#!/usr/bin/env bash
# Smoke test of the installed package (issue 32): build the sdist and the wheel, install the wheel
# into a fresh virtualenv, and run the commands a user starts with from a folder that is not the
# repository, so that only what the wheel carries (palettes, the shipped checkpoint) is there.
#
#   bash scripts/wheel_smoke.sh            # uses .venv (make test creates it)
#   PLMD_SMOKE_KEEP=1 bash scripts/wheel_smoke.sh   # keep the temporary folder to look at
#
# The wheel is built from the sdist (python -m build does that), which also checks that the sdist
# carries everything a wheel needs. Installing the wheel's dependencies (torch 2.13.0 CPU first of
# all) comes from pip's cache when it has them, else from PyPI.
set -euo pipefail

REPO=$(cd "$(dirname "$0")/.." && pwd)
PY="$REPO/.venv/bin/python"
[ -x "$PY" ] || { echo "wheel_smoke: $PY missing; run make test (or make venv) first" >&2; exit 1; }

WORK=$(mktemp -d "${TMPDIR:-/tmp}/plmd-wheel-smoke.XXXXXX")
cleanup() { if [ "${PLMD_SMOKE_KEEP:-0}" = 1 ]; then echo "wheel_smoke: kept $WORK"; else rm -rf "$WORK"; fi; }
trap cleanup EXIT
START=$SECONDS
step() { echo "--- wheel_smoke [$((SECONDS - START))s]: $*"; }
fail() { echo "wheel_smoke: FAILED: $*" >&2; exit 1; }

step "build the sdist and the wheel"
"$PY" -m build --version >/dev/null 2>&1 || "$PY" -m pip install --quiet "build>=1.0"
"$PY" -m build --outdir "$WORK/dist" "$REPO" >"$WORK/build.log" 2>&1 || { tail -30 "$WORK/build.log" >&2; fail "python -m build"; }
WHEEL=$(ls "$WORK"/dist/plmd-*.whl)
SDIST=$(ls "$WORK"/dist/plmd-*.tar.gz)
ls -l "$WHEEL" "$SDIST"
"$PY" -m zipfile -l "$WHEEL" >"$WORK/wheel.txt"  # listings to files: grep -q in a pipe would fail it (pipefail)
tar tzf "$SDIST" >"$WORK/sdist.txt"
for f in palettes/plmd.json checkpoints/plmd-deep-h420/config.json checkpoints/plmd-deep-h420/model.safetensors \
         checkpoints/oneshot-deep-h420/model.safetensors; do
    grep -q "plmd_cli/_data/$f" "$WORK/wheel.txt" || fail "the wheel lacks plmd_cli/_data/$f"
    grep -q "/$f\$" "$WORK/sdist.txt" || fail "the sdist lacks $f"
done

step "install the wheel into a fresh virtualenv"
python3 -m venv "$WORK/venv"
"$WORK/venv/bin/python" -m pip install --quiet --disable-pip-version-check "$WHEEL" \
    || fail "pip install of the wheel"
PLMD="$WORK/venv/bin/plmd"

# A user's folder: nothing of the repository in it but one example map.
mkdir "$WORK/user"
cd "$WORK/user"
cp "$REPO/examples/house-000000_step150_partial.png" partial.png
unset PLMD_CHECKPOINT PLMD_PALETTE_DIR
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-2}

step "plmd palette list"
"$PLMD" palette list --json >palettes.json || fail "plmd palette list"
"$WORK/venv/bin/python" - <<'EOF' || fail "plmd palette list does not list the shipped palettes"
import json
names = {p["name"] for p in json.load(open("palettes.json"))["palettes"]}
files = [p["file"] for p in json.load(open("palettes.json"))["palettes"]]
assert {"plmd", "semexp", "mpcat40"} <= names, names
assert all("/plmd_cli/_data/palettes/" in f for f in files), files  # the installed copy, not the clone's
print("palettes:", ", ".join(sorted(names)))
EOF

step "plmd complete (the shipped checkpoint)"
"$PLMD" complete partial.png --out pred.png --json >complete.json || fail "plmd complete"
[ -s pred.png ] || fail "plmd complete wrote no pred.png"
grep -q "plmd_cli/_data/checkpoints/plmd-deep-h420" complete.json || fail "plmd complete did not use the installed checkpoint"

step "plmd localize"
"$PLMD" localize pred.png --goal chair --json >localize.json || fail "plmd localize"
grep -q '"candidates"' localize.json || fail "plmd localize wrote no candidates list"

step "plmd scenes generate / export, plmd maps info"
"$PLMD" scenes generate --out scenes --count 1 --seed 5000 >/dev/null || fail "plmd scenes generate"
"$PLMD" scenes export scenes/house-005000.json --out house.npz >/dev/null || fail "plmd scenes export"
"$PLMD" maps info house.npz --json >info.json || fail "plmd maps info house.npz"
grep -q '"layout": "semexp16"' info.json || fail "plmd maps info did not read the semexp16 layout"
"$PLMD" maps info pred.png >/dev/null || fail "plmd maps info pred.png"

step "plmd navigate (one short episode with the shipped checkpoint)"
"$PLMD" navigate --num-episodes 1 --houses 5000 --max-steps 60 --plmd --diffuse 20,100 --diffuse-steps 5 \
    --out nav --json >navigate.json || fail "plmd navigate"
grep -q '"ran": 1' navigate.json || fail "plmd navigate ran no episode"
[ -s nav/run.json ] || fail "plmd navigate wrote no nav/run.json"

step "plmd report main"
"$PLMD" report main --runs nav --format markdown >report-nav.md || fail "plmd report main --runs nav"
"$PLMD" report main --runs "$REPO/results" --format markdown >report.md || fail "plmd report main --runs results"
grep -q "n=" report.md || fail "plmd report main found no record in $REPO/results"

step "a missing checkpoint is one sentence, exit 1"
set +e
PLMD_CHECKPOINT="$WORK/none" "$PLMD" complete partial.png --out x.png 2>err.txt
code=$?
set -e
[ "$code" = 1 ] || fail "a missing checkpoint exited with $code, not 1"
grep -q Traceback err.txt && fail "a missing checkpoint printed a traceback"

step "passed in $((SECONDS - START)) s"
