"""Probe: does a PEANUT-style "goal within 1 m" head find hidden goals better than class
probabilities? Fine-tunes a oneshot checkpoint with one extra output channel per category and
prints JSON goal-hit rates on the val pairs (all cells at the dataset's 128 px, no crop).

    .venv/bin/python experiments/probes/goal_head_probe.py --steps 1500 --goal-weight 1.0
    .venv/bin/python experiments/probes/goal_head_probe.py --steps 1500 --goal-weight 0   # the control

The head (sigmoid per category) is trained with binary cross-entropy against "this cell lies
within 1 m of a cell of the category in the true layout" over every cell, beside the net's own
cross-entropy on unknown cells (the training loss of the oneshot variant), for `--steps` batches
of 8 (flip / rot90 augmented) at a constant `--lr` without EMA. Readouts per goal trial (those of
`plmd evaluate`: a category in the true layout that the input does not show), each a hit when
the chosen cell is within 1 m of the goal:
- softmax: the net's class probabilities through localize_probability (evaluate's goal hit (prob.));
- head / head_smooth / head_unknown: the argmax of the head's map (Gaussian-smoothed, sigma 2
  cells; only over unknown cells); head_mass: the head's map through localize_probability;
- softmax_x_head: their product through localize_probability.

Measured 2026-12-22 (oneshot-deep-h420, runs/data-h60 val + data-s120 train, 373 trials, 16 min
of 2 EPYC threads each): the head after 1,500 steps is at chance (head 0.080, head_mass 0.083,
head_unknown 0.062; chance 0.086), its product with the softmax 0.204, while the same net's softmax
rose from 0.180 (the shipped weights) to 0.231; with --goal-weight 0 (no head loss) the softmax
reached 0.233. The rise comes from the extra steps at a lower rate, not from the head: what led to
`plmd train --lr-decay cosine` (MODEL_CARD). A BCE over all cells and 15 categories is dominated
by easy negatives; a head that learns needs more steps, a positive weight or a focal loss.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage

from oneshot_probe import best_cell, category_probs, draw_batch, fine_tune, load_oneshot, widen
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.train import masked_cross_entropy
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN
from plmd_cli.report.evaluate import OBJECTNAV_GOALS, goal_trials
from plmd_cli.report.metrics import goal_hit

READOUTS = ("softmax", "head", "head_smooth", "head_unknown", "head_mass", "softmax_x_head")


def within_radius(target: np.ndarray, n: int, mpp: float, radius_m: float = 1.0) -> np.ndarray:
    """(H, W) labels -> (n, H, W) float32: 1 where a cell of category k lies within radius_m."""
    out = np.zeros((n, *target.shape), np.float32)
    for k in range(n):
        goal = target == CATEGORY_BASE + k
        if goal.any():
            out[k] = ndimage.distance_transform_edt(~goal) * mpp <= radius_m
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/oneshot-deep-h420")
    ap.add_argument("--train", default="runs/data-h60,runs/data-s120")
    ap.add_argument("--val", default="runs/data-h60")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--goal-weight", type=float, default=1.0)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    model = load_oneshot(args.checkpoint)
    pal, codec, unet = model.palette, model.codec, model.main_net.unet
    n = pal.n
    forward = widen(model, n, bias=-4.0, noise=1e-3)  # sigmoid(-4) = 0.018: few cells near a goal

    train = LabelMapPairs(args.train, split="train", palette=pal)
    mpp = [r["metres_per_pixel"] for r in train.records]

    def step_loss(g):
        idx, labels = draw_batch(train, g)
        target, inp = labels[:, 0], labels[:, 1]
        logits, goal_logits = forward(inp)
        goal = torch.from_numpy(np.stack([within_radius(t.numpy(), n, mpp[int(i)]) for t, i in zip(target, idx)]))
        loss = masked_cross_entropy(logits, codec.classes(target, "combined"), inp == UNKNOWN)
        return loss + args.goal_weight * F.binary_cross_entropy_with_logits(goal_logits, goal)

    t0 = time.time()
    fine_tune(unet, args.steps, args.lr, step_loss)
    val = LabelMapPairs(args.val, split="val", palette=pal)
    rows = []
    with torch.inference_mode():
        for i, rec in enumerate(val.records):
            _, inp = val.labels(i)
            ref, scale = val.datasets[0].read(rec, "truth"), rec["metres_per_pixel"]
            logits, goal_logits = forward(torch.from_numpy(inp.astype(np.int64))[None])
            cat = category_probs(logits, inp, n)
            seen = inp != UNKNOWN
            head = torch.sigmoid(goal_logits[0]).numpy()
            for name, lab in goal_trials(inp, ref, pal, OBJECTNAV_GOALS).items():
                c = lab - CATEGORY_BASE
                h = head[c]

                def by_mass(p):
                    return best_cell(p, pal, name, scale)

                picks = {"softmax": by_mass(cat), "head": np.unravel_index(int(np.argmax(h)), h.shape),
                         "head_smooth": np.unravel_index(int(np.argmax(ndimage.gaussian_filter(h, 2.0))), h.shape),
                         "head_unknown": np.unravel_index(int(np.argmax(np.where(seen, 0, h))), h.shape),
                         "head_mass": by_mass(h), "softmax_x_head": by_mass(cat[c] * h)}
                rows.append({"goal": name} | {r: bool(goal_hit(rc, ref, lab, scale)) for r, rc in picks.items()})
    by_goal: dict[str, list] = {}
    for r in rows:
        by_goal.setdefault(r["goal"], []).append(r)
    print(json.dumps({
        "checkpoint": args.checkpoint, "steps": args.steps, "goal_weight": args.goal_weight, "lr": args.lr,
        "trials": len(rows), "goal_hit": {r: round(float(np.mean([x[r] for x in rows])), 3) for r in READOUTS},
        "by_goal": {gname: {"trials": len(rs)} | {r: round(float(np.mean([x[r] for x in rs])), 3) for r in READOUTS}
                    for gname, rs in sorted(by_goal.items())},
        "seconds": round(time.time() - t0, 1)}, indent=1))


if __name__ == "__main__":
    main()
