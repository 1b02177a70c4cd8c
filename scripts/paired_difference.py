"""Paired difference of one metric between two `plmd evaluate` runs (or two variants of one run) over
the pairs both scored, with a 95 % bootstrap interval that resamples houses; prints JSON.

    .venv/bin/python scripts/paired_difference.py runs/eval-end50 plmd_mode runs/eval-end50 free --metric psnr

Why houses: the val pairs of one house share its layout, so they are not independent; resampling
pairs would make the interval too narrow. A per-goal metric (goal_hits, goal_hits_prob) is paired
per goal trial: its mean difference is the difference of the two hit rates. Reads each run's
pairs.jsonl (or the records of its evaluation.json, as committed under results/), or the per-pair
records of a `experiments/probes/tta_probe.py --out` file (variants named CHECKPOINT@VIEWS); RUN_A+RUN_B
pools the pairs of several runs of different houses (give both sides' parts in the same order).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from plmd_cli.report.tables.transfer import house_bootstrap


def records(run: str) -> dict[str, dict]:
    if "+" in run:  # several record sets of different houses, scored as one; pair ids repeat across
        # datasets (h0000_... is each collect's first house), so each part keeps its own namespace
        return {f"{i}:{k}": v | {"scene": f"{i}:{v.get('scene')}"} for i, part in enumerate(run.split("+"))
                for k, v in records(part).items()}
    folder = Path(run)
    if folder.is_file():  # a experiments/probes/tta_probe.py --out file: the same per-pair records
        rows = json.loads(folder.read_text())["pairs_records"]
    elif (folder / "pairs.jsonl").is_file():
        rows = [json.loads(line) for line in (folder / "pairs.jsonl").read_text().splitlines() if line.strip()]
    else:
        rows = json.loads((folder / "evaluation.json").read_text())["records"]
    return {r["id"]: r for r in rows}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_a")
    ap.add_argument("variant_a")
    ap.add_argument("run_b")
    ap.add_argument("variant_b")
    ap.add_argument("--metric", default="psnr", help="a per-pair metric of evaluate's records (psnr, accuracy, goal_hits_prob, ...)")
    ap.add_argument("--resamples", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    a, b = records(args.run_a), records(args.run_b)
    by_house: dict[str, list[float]] = {}
    per_trial = False
    for pair in sorted(set(a) & set(b)):
        x = a[pair]["variants"].get(args.variant_a, {}).get(args.metric)
        y = b[pair]["variants"].get(args.variant_b, {}).get(args.metric)
        if isinstance(x, dict) and isinstance(y, dict):  # goal_hits(_prob): one paired difference per goal trial
            per_trial = True
            by_house.setdefault(str(a[pair].get("scene")), []).extend(float(x[k]) - float(y[k]) for k in x if k in y)
        elif x is not None and y is not None:
            by_house.setdefault(str(a[pair].get("scene")), []).append(x - y)
    if not by_house:
        raise SystemExit(f"no pair has {args.metric} for both {args.variant_a} and {args.variant_b}.")
    houses = sorted(by_house)
    diff = np.concatenate([by_house[h] for h in houses])
    _, lo, hi = house_bootstrap(list(diff), [h for h in houses for _ in by_house[h]], args.resamples, args.seed)
    print(json.dumps({"a": f"{args.run_a}:{args.variant_a}", "b": f"{args.run_b}:{args.variant_b}", "metric": args.metric,
                      "pairs": int(diff.size), "unit": "goal trials" if per_trial else "pairs", "houses": len(houses), "mean_difference": round(float(diff.mean()), 4),
                      "interval_95": [round(float(lo), 4), round(float(hi), 4)],
                      "a_better_pairs": int((diff > 0).sum()), "a_worse_pairs": int((diff < 0).sum())}))


if __name__ == "__main__":
    main()
