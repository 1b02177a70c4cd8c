"""Where a model's first-step belief goes wrong on a dataset's unseen in-house cells; prints JSON.

    .venv/bin/python benchmarks/mode_confusion.py --data runs/data-h60 \
        --checkpoints checkpoints/plmd-deep-h420,checkpoints/oneshot-deep-h420

The mode is the argmax of the first reverse step's belief over every label (a oneshot model's
prediction). Over the cells unknown in the input and inside the true layout of every val pair, it
tabulates the true class (free, obstacle, category) against the predicted one (outside / unknown,
free, obstacle, any category). For the goal trials of `plmd evaluate` (report.evaluate.goal_trials)
it also compares the goal category's probability on the goal's unseen cells with its mean over
the other unseen in-house cells (the lift; per trial, its median), and the largest probability
per map. Measured on 2026-12-15: the shipped PLMD model calls 29 % of the unseen free cells
"outside", the oneshot baseline 12 % (most of PLMD's accuracy gap), and PLMD's median lift is
below 1 (0.79; the baseline 1.21): its goal probabilities are peaked at the wrong places.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

GROUPS = ("outside", "free", "obstacle", "category")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--checkpoints", required=True, help="comma list of checkpoint folders")
    ap.add_argument("--split", default="val")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from plmd_cli.data.torch_dataset import LabelMapPairs
    from plmd_cli.diffusion.checkpoint import load_checkpoint
    from plmd_cli.diffusion.sample import predict_labels
    from plmd_cli.labelmap import FREE, OBSTACLE, UNKNOWN
    from plmd_cli.report.evaluate import OBJECTNAV_GOALS, goal_trials

    def group(labels: np.ndarray) -> np.ndarray:
        return np.select([labels == UNKNOWN, labels == FREE, labels == OBSTACLE], [0, 1, 2], 3)

    ds = LabelMapPairs(args.data, split=args.split, supervision="truth")
    out = {"data": args.data, "split": args.split, "pairs": len(ds), "rows": GROUPS[1:], "columns": GROUPS, "models": {}}
    for ck in args.checkpoints.split(","):
        model, _ = load_checkpoint(ck)
        model.eval()
        counts = np.zeros((4, 4), np.int64)
        on_goal, elsewhere, peak = [], [], []
        for start in range(0, len(ds), args.batch):
            pairs = [ds.labels(j) for j in range(start, min(start + args.batch, len(ds)))]
            truth, inp = (np.stack(p) for p in zip(*pairs))
            extras: dict = {}
            predict_labels(model, torch.from_numpy(inp.astype(np.int64)), steps=1,
                           generator=torch.Generator().manual_seed(0), extras=extras)
            mode = extras["label_probs"].argmax(1).numpy()
            region = (inp == UNKNOWN) & (truth != UNKNOWN)
            np.add.at(counts, (group(truth[region]), group(mode[region])), 1)
            probs = extras["label_probs"].numpy()
            for b in range(len(pairs)):
                unseen = region[b]
                for lab in goal_trials(inp[b], truth[b], ds.palette, OBJECTNAV_GOALS).values():
                    goal = unseen & (truth[b] == lab)
                    if goal.any():
                        p = probs[b, lab]
                        on_goal.append(p[goal].mean())
                        elsewhere.append(p[unseen & ~goal].mean())
                        peak.append(p[unseen].max())
        on_goal, elsewhere = np.array(on_goal), np.array(elsewhere)
        rows = counts[1:] / np.maximum(counts[1:].sum(1, keepdims=True), 1)
        out["models"][ck] = {"share_of_region": (counts[1:].sum(1) / counts.sum()).round(3).tolist(),
                             "rows": rows.round(3).tolist(),
                             "structure_accuracy": round(float(np.trace(counts[1:, 1:]) / counts.sum()), 3),
                             "goal_trials": len(on_goal),
                             "goal_lift": round(float(on_goal.mean() / elsewhere.mean()), 2),
                             "goal_lift_median": round(float(np.median(on_goal / np.maximum(elsewhere, 1e-9))), 2),
                             "goal_peak_probability": round(float(np.mean(peak)), 3)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
