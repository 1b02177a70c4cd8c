"""Obstacle IoU taken apart: of the unseen in-house cells the true map blocks, the share each map blocks
too, split by their true label (obstacle: walls and uncategorised furniture; a category object), and
the share of the cells a map blocks that are truly blocked (precision). For the shipped model's
posterior mode and the two layout oracles' maps (report/oracle.py) on a split; prints JSON.

    .venv/bin/python experiments/probes/blocked_split.py --data runs/data-h60 --split val   # ~7 min, one thread

Measured 2026-12-22 on the 456 held-out pairs: the model card's "How many hidden goals can be found
at all" (the walls oracle blocks 58 % / 2 %, the mode 41 % / 33 %).
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from plmd_cli.data.store import open_dataset
from plmd_cli.diffusion.complete import Completer, decide_mode, map_seed
from plmd_cli.labelmap import CATEGORY_BASE, OBSTACLE, UNKNOWN
from plmd_cli.report.evaluate import EvaluateConfig
from plmd_cli.report.metrics import obstacle_cells
from plmd_cli.report.oracle import ORACLES, LayoutOracle


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--checkpoint", default="checkpoints/plmd-deep-h420")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = open_dataset(args.data)
    cfg = EvaluateConfig(data=args.data)
    completer = Completer.load(args.checkpoint, palette=ds.palette)
    oracle = LayoutOracle(ds)
    counts = {k: np.zeros(5, np.int64) for k in ("plmd_mode",) + ORACLES}  # wall hit/all, object hit/all, false
    blocked_total = np.zeros(len(counts), np.int64)
    for pair in ds.split(args.split):
        inp, ref = ds.read(pair, "input"), ds.read(pair, "truth")
        region = (inp == UNKNOWN) & (ref != UNKNOWN)
        belief = completer.first_step_beliefs(inp[None], [map_seed(cfg.pair_seed(pair["id"]), 0)])
        maps = {"plmd_mode": decide_mode(inp[None], belief)[0]}
        maps |= {k: np.where(inp == UNKNOWN, v.argmax(0), inp) for k, v in oracle.shares(pair, ref).items()}
        wall, obj = (ref == OBSTACLE) & region, (ref >= CATEGORY_BASE) & region
        for i, (name, pred) in enumerate(maps.items()):
            blocked = obstacle_cells(pred) & region
            counts[name] += [(blocked & wall).sum(), wall.sum(), (blocked & obj).sum(), obj.sum(),
                             (blocked & ~(wall | obj)).sum()]
            blocked_total[i] += blocked.sum()
    out = {name: {"obstacle_labelled_recall": c[0] / c[1], "category_recall": c[2] / c[3],
                  "precision": 1 - c[4] / total, "category_share_of_blocked_truth": c[3] / (c[1] + c[3])}
           for (name, c), total in zip(counts.items(), blocked_total)}
    print(json.dumps({k: {m: round(float(v), 4) for m, v in d.items()} for k, d in out.items()}, indent=1))


if __name__ == "__main__":
    main()
