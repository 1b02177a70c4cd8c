#!/usr/bin/env python3
"""Copy an evaluation record for results/ with only what `plmd report transfer` pairs on: the
aggregates whole, and per pair its id, scene and, of the variants the table shows (free-fill,
chance, the one-shot baseline, PLMD's posterior mode), psnr, semantic_miou, goal_hits and
goal_hits_prob (floats to 4 decimals). A full record of 456 pairs is ~1 MB; this keeps ~1/5.

    .venv/bin/python scripts/slim_evaluation.py runs/eval-broad-loft experiments/transfer/eval-broad-loft
"""

import json
import sys
from pathlib import Path

KEEP = ("psnr", "semantic_miou", "goal_hits", "goal_hits_prob")
VARIANTS = ("free", "chance", "oneshot", "plmd_mode")


def _round(v):
    if isinstance(v, float):
        return round(v, 4)
    if isinstance(v, dict):
        return {k: _round(x) for k, x in v.items()}
    return v


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit("usage: scripts/slim_evaluation.py SOURCE_FOLDER DEST_FOLDER")
    src, dst = Path(sys.argv[1]), Path(sys.argv[2])
    doc = json.loads((src / "evaluation.json").read_text())
    doc["records"] = [{"id": r["id"], "scene": r.get("scene"),
                       "variants": {v: {k: _round(m[k]) for k in KEEP if k in m} for v, m in r["variants"].items()
                                    if v in VARIANTS}}
                      for r in doc.get("records") or []]
    doc["slimmed"] = {"from": str(src), "kept_per_pair": list(KEEP), "variants_per_pair": list(VARIANTS), "by": "scripts/slim_evaluation.py"}
    dst.mkdir(parents=True, exist_ok=True)
    tmp = dst / "evaluation.json.tmp"
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    tmp.replace(dst / "evaluation.json")
    print(f"{dst / 'evaluation.json'}: {len(doc['records'])} pairs, {(dst / 'evaluation.json').stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
