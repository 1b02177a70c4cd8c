"""Is evaluate's goal pick the limit? Goal hits of other pick rules on the same per-category
probabilities: the probability mass within discs of other radii, the mass of p^gamma, and P(some
goal cell within 1 m) under independent cells (-log(1 - p) summed over the disc). For the shipped
PLMD and one-shot checkpoints, beliefs of 1 and 8 views (Completer.view_beliefs); prints JSON.

    .venv/bin/python experiments/probes/pick_rules.py --data runs/data-new24 --split train   # ~9 min, two threads

Measured 2026-12-22 on the 24 new houses (680 trials): no rule beats evaluate's (mass within the
1 m hit radius) by more than 0.006; the model card's "Eight views at test time".
"""

from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import torch
from scipy import ndimage

from plmd_cli.data.store import open_dataset
from plmd_cli.diffusion.complete import DIHEDRAL_VIEWS, Completer, map_seed
from plmd_cli.labelmap import UNKNOWN
from plmd_cli.mapping.disc import disk
from plmd_cli.report.evaluate import EvaluateConfig, goal_trials
from plmd_cli.report.metrics import goal_hit

# name -> (score, disc radius in m, exponent); "mass" sums p**exponent over the disc, "any" -log(1 - p)
RULES = {**{f"mass{r}": ("mass", r, 1.0) for r in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)},
         **{f"pow{g}": ("mass", 1.0, g) for g in (0.5, 0.75, 1.5, 2.0)}, "any": ("any", 1.0, 1.0)}


def pick(p: np.ndarray, kind: str, radius_m: float, exponent: float, mpp: float) -> tuple[int, int]:
    """The cell whose disc scores best; ties towards the middle of a blob, as localize_probability."""
    rad = max(1, int(round(radius_m / mpp)))
    q = -np.log1p(-np.minimum(p, 0.999)) if kind == "any" else p ** exponent
    score = cv2.filter2D(q.astype(np.float32), -1, disk(rad).astype(np.float32), borderType=cv2.BORDER_CONSTANT)
    score = score + 1e-3 * ndimage.gaussian_filter(p, rad / 2)
    return np.unravel_index(int(np.argmax(score)), score.shape)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--checkpoints", default="checkpoints/plmd-deep-h420,checkpoints/oneshot-deep-h420")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    ds = open_dataset(args.data)
    pairs = ds.split(args.split)
    cfg = EvaluateConfig(data=args.data)
    completers = {ck.rstrip("/").split("/")[-1]: Completer.load(ck, palette=ds.palette) for ck in args.checkpoints.split(",")}
    hits: dict[str, list[bool]] = {}
    for start in range(0, len(pairs), 8):
        chunk = pairs[start : start + 8]
        inp = np.stack([ds.read(p, "input") for p in chunk])
        truth = np.stack([ds.read(p, "truth") for p in chunk])
        seeds = [map_seed(cfg.pair_seed(p["id"]), 0) for p in chunk]
        beliefs = {}
        for name, comp in completers.items():
            per_view = comp.view_beliefs(inp, seeds, DIHEDRAL_VIEWS)
            beliefs[f"{name}@1"], beliefs[f"{name}@8"] = per_view[0], np.mean(per_view, axis=0)
        for b, pair in enumerate(chunk):
            mpp = ds.metres_per_pixel(pair)[0]
            for goal, lab in goal_trials(inp[b], truth[b], ds.palette, cfg.goals).items():
                for model, belief in beliefs.items():
                    p = np.clip(belief[b, lab] * (inp[b] == UNKNOWN), 0, 1).astype(np.float32)
                    for rule, spec in RULES.items():
                        hit = goal_hit(pick(p, *spec, mpp), truth[b], lab, mpp, cfg.hit_radius_m)
                        hits.setdefault(f"{model}/{rule}", []).append(bool(hit))
    print(json.dumps({k: [round(float(np.mean(v)), 4), len(v)] for k, v in hits.items()}, indent=1))


if __name__ == "__main__":
    main()
