#!/usr/bin/env python3
"""Copy an evaluation record with only what one report table pairs on: the aggregates whole, and
per pair its id, scene and, of the variants the table shows, the metrics it pairs (floats to 4
decimals). A full record of 456 pairs is ~1-2 MB; this keeps ~1/5 (transfer) or ~1/10 (variants).

- transfer (default): free-fill, chance, the one-shot baseline and PLMD's posterior mode; psnr,
  semantic_miou, goal_hits, goal_hits_prob;
- variants: the model's sample and posterior mode; psnr, psnr_full, semantic_miou, goal_hits_prob.

    .venv/bin/python scripts/slim_evaluation.py runs/eval-broad-loft experiments/transfer/eval-broad-loft
    .venv/bin/python scripts/slim_evaluation.py --for variants runs/budget/eval-ir-sde experiments/variants/eval-ir-sde
"""

import json
import sys
from pathlib import Path

TABLES = {  # table -> (metrics kept per pair, variants kept per pair)
    "transfer": (("psnr", "semantic_miou", "goal_hits", "goal_hits_prob"), ("free", "chance", "oneshot", "plmd_mode")),
    "variants": (("psnr", "psnr_full", "semantic_miou", "goal_hits_prob"), ("plmd", "plmd_mode")),
}


def _round(v):
    if isinstance(v, float):
        return round(v, 4)
    if isinstance(v, dict):
        return {k: _round(x) for k, x in v.items()}
    return v


def main() -> None:
    args = sys.argv[1:]
    table = "transfer"
    if args[:1] == ["--for"] and len(args) > 1:
        table, args = args[1], args[2:]
    if len(args) != 2 or table not in TABLES:
        sys.exit(f"usage: scripts/slim_evaluation.py [--for {'|'.join(TABLES)}] SOURCE_FOLDER DEST_FOLDER")
    src, dst = Path(args[0]), Path(args[1])
    keep, variants = TABLES[table]
    doc = json.loads((src / "evaluation.json").read_text())
    doc["records"] = [{"id": r["id"], "scene": r.get("scene"),
                       "variants": {v: {k: _round(m[k]) for k in keep if k in m} for v, m in r["variants"].items()
                                    if v in variants}}
                      for r in doc.get("records") or []]
    doc["slimmed"] = {"from": str(src), "kept_per_pair": list(keep), "variants_per_pair": list(variants), "by": f"scripts/slim_evaluation.py --for {table}"}
    dst.mkdir(parents=True, exist_ok=True)
    tmp = dst / "evaluation.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    tmp.replace(dst / "evaluation.json")
    print(f"{dst / 'evaluation.json'}: {len(doc['records'])} pairs, {(dst / 'evaluation.json').stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
