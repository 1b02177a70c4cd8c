"""Does the model's belief help a learned frontier value? ("Learning over Subgoals" style: a
classifier of whether the goal lies behind a frontier piece, from per-piece features.) Reads the
decisions of a `benchmarks/frontier_choice.py --out` record; per feature set, a logistic regression
fitted on 4/5 of the episodes predicts the other fifth (GroupKFold over episodes); the robot would
take the piece of highest predicted chance. Scored as the benchmark scores its rules: hit, and hit
against the uniform control's rule, decision by decision, bootstrap over episodes. Prints JSON.

    .venv/bin/python experiments/probes/frontier_classifier.py runs/frontier-choice/fbe-40-house.json   # seconds

Measured 2026-12-25 on the first 40 large-set ON episodes (1,089 decisions): area features alone
(the control's mass, its mass per metre, its cost) +0.031 [+0.009, +0.055] over the hand rule;
adding the model's features (its mass, mass per metre, cost, house area, density over area)
+0.025 [+0.003, +0.045]: the classifier gains from tuning the rule on area, the model adds nothing.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold

from plmd_cli.nav.belief import C0_M

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("frontier_choice", ROOT / "benchmarks" / "frontier_choice.py")
fc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fc)
FAR_M = 50.0  # the cost of a piece a belief puts no mass behind


def _cost(value: tuple) -> float:
    return value[1] if np.isfinite(value[1]) else FAR_M


def features(piece: dict, with_model: bool) -> list[float]:
    u, m, h = piece["uniform"], piece.get("model", (0.0, FAR_M)), piece.get("house", (0.0, FAR_M))
    out = [np.log(u[0] + 1e-6), np.log(u[0] / (_cost(u) + C0_M) + 1e-6), _cost(u)]
    if with_model:
        out += [np.log(m[0] + 1e-6), np.log(m[0] / (_cost(m) + C0_M) + 1e-6), _cost(m), np.log(h[0] + 1e-6),
                np.log(m[0] + 1e-6) - np.log(u[0] + 1e-6)]
    return out


def cross_validated(decisions: list[dict], with_model: bool, folds: int = 5) -> dict:
    rows = [(i, k, features(p, with_model), p["truth"][0] > 0, d["episode"])
            for i, d in enumerate(decisions) for k, p in d["pieces"].items() if p.get("uniform", (0.0,))[0] > 0]
    x = np.array([r[2] for r in rows])
    y = np.array([r[3] for r in rows])
    groups = np.array([r[4] for r in rows])
    chance = np.zeros(len(rows))
    for train, test in GroupKFold(folds).split(x, y, groups):
        chance[test] = LogisticRegression(max_iter=2000).fit(x[train], y[train]).predict_proba(x[test])[:, 1]
    best: dict[int, tuple[str, float]] = {}
    for (i, k, *_), c in zip(rows, chance):
        if i not in best or c > best[i][1]:
            best[i] = (k, c)
    hit, d_hit = {}, {}
    for i, (k, _) in best.items():
        d = decisions[i]
        mine = float(d["pieces"][k]["truth"][0] > 0)
        ku = fc.choose(d["pieces"], 0.0)
        control = float(ku is not None and d["pieces"][ku]["truth"][0] > 0)
        hit.setdefault(d["episode"], []).append(mine)
        d_hit.setdefault(d["episode"], []).append(mine - control)
    return {"decisions": len(best), "hit": fc._bootstrap(hit), "hit_vs_uniform": fc._bootstrap(d_hit)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("record", type=Path, help="a benchmarks/frontier_choice.py --out file")
    args = ap.parse_args()
    decisions = json.loads(args.record.read_text())["decision_records"]
    print(json.dumps({"record": str(args.record), "area features": cross_validated(decisions, False),
                      "area and model features": cross_validated(decisions, True)}, indent=1))


if __name__ == "__main__":
    main()
