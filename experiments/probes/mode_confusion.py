"""Where a model's first-step belief goes wrong on a dataset's unseen in-house cells; prints JSON.

    .venv/bin/python experiments/probes/mode_confusion.py --data runs/data-h60 \
        --checkpoints checkpoints/plmd-deep-h420,checkpoints/oneshot-deep-h420 --temperatures 1,2,3 \
        --png docs/evaluate/goal_beliefs.png

The belief is what `plmd evaluate` reads its posterior mode and goal probabilities from: the first
reverse step at the checkpoint's default steps, with evaluate's seeds and precision (a oneshot
model's prediction), computed without the rest of the chain (Completer.first_step_beliefs). Over the
cells unknown in the input and inside the true layout of every pair of the split, it tabulates
the true class (free, obstacle, category) against the mode's (outside / unknown, free, obstacle,
any category). For evaluate's goal trials (report.evaluate.goal_trials) it compares the goal
category's probability on the goal's unseen cells with its mean over the other unseen in-house
cells (the lift; per trial, its median), the largest probability per map, and the goal hit of
evaluate's probability pick (1 m disc of most goal probability) after a softmax temperature on
the belief (q ~ p^(1/tau) over every label; tau = 1 is evaluate's "goal hit (prob.)" exactly).
`--draws K` averages each model's belief over K draws of x_T (draw 0 is evaluate's), and `--mix`
also scores the mean of the listed models' beliefs as a model "mix": whether more draws or an
ensemble find goals that one belief misses. `--belief-steps 0,8,16,24` scores the belief of later
steps of the same chain run too (and `--step-mean` their mean): there the semantic net sees an
obstacle guide that has committed to a structure.
`--png` draws every `--png-every`-th goal trial: input, truth, then each model's goal probability
(white = the map's largest) with the goal's true cells in red and the pick's hit or miss at tau = 1.
Measured on 2026-12-15 (val split of runs/data-h60): the model card's fine-tuning and end-share
sections; every figure measured before 2026-12-21 used one noise for all pairs (`--noise shared`).
`--belief-steps`, 2026-12-22: the README's Map quality (later steps find fewer goals).
`--obstacle-thresholds 0.5,0.3,0.2` also scores evaluate's obstacle IoU of the map "obstacle
where the belief's obstacle-or-object mass >= θ" beside the mode's (argmax): the IoU-optimal
decision on a rare class sits below 0.5, so this says how much of the IoU gap is the decision
rule rather than the model (2026-12-22: the README's Map quality).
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
    ap.add_argument("--temperatures", default="1", help="comma list of softmax temperatures for the goal hits")
    ap.add_argument("--limit", type=int, help="the first N pairs of the split only")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--png", help="draw some goal trials with each model's goal probability here")
    ap.add_argument("--png-every", type=int, default=60, help="draw every n-th goal trial")
    ap.add_argument("--draws", type=int, default=1, help="average each model's belief over this many noise draws of x_T")
    ap.add_argument("--noise", default="per-pair", help="per-pair | shared: evaluate's --noise (its records before 2026-12-21: shared)")
    ap.add_argument("--mix", action="store_true", help="also score the mean of the models' beliefs (model 'mix')")
    ap.add_argument("--belief-steps", default="0", help="comma list of chain steps (0: the first) whose beliefs to score; "
                    "a diffusion model's entries are then named CKPT@K")
    ap.add_argument("--step-mean", action="store_true", help="also score the mean of those steps' beliefs (CKPT@mean)")
    ap.add_argument("--obstacle-thresholds", default="", help="comma list of θ: also score the obstacle IoU of the map "
                    "'obstacle where P(obstacle or object) >= θ' (the mode's argmax is evaluate's)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from plmd_cli.data.store import open_dataset
    from plmd_cli.diffusion.complete import Completer, map_seed
    from plmd_cli.labelmap import FREE, OBSTACLE, UNKNOWN, labels_to_rgb
    from plmd_cli.report.evaluate import EvaluateConfig, goal_trials

    def group(labels: np.ndarray) -> np.ndarray:
        return np.select([labels == UNKNOWN, labels == FREE, labels == OBSTACLE], [0, 1, 2], 3)

    ds = open_dataset(args.data)
    pairs = ds.split(args.split)[: args.limit]
    cfg = EvaluateConfig(data=args.data, noise=args.noise)
    temperatures = [float(t) for t in args.temperatures.split(",")]
    thresholds = [float(t) for t in args.obstacle_thresholds.split(",") if t]
    out = {"data": args.data, "split": args.split, "pairs": len(pairs), "rows": GROUPS[1:], "columns": GROUPS, "models": {}}
    drawn: dict[int, list] = {}  # goal trial number -> [input, truth, goal name, (probability, hit) per model]
    checkpoints = args.checkpoints.split(",")
    completers = [Completer.load(ck, device="cpu", palette=ds.palette, precision=cfg.precision) for ck in checkpoints]
    at = [int(k) for k in args.belief_steps.split(",")]
    # One entry per scored belief: a oneshot model has one; a diffusion model one per listed step (+ their mean).
    def entries(ck, comp):
        if comp.model.cfg.spec.oneshot or (at == [0] and not args.step_mean):
            return [ck]
        return [f"{ck}@{k}" for k in at] + ([f"{ck}@mean"] if args.step_mean else [])
    names = [name for ck, comp in zip(checkpoints, completers) for name in entries(ck, comp)]
    if args.mix:
        names.append("mix")
    tallies = {ck: Tally(temperatures, thresholds) for ck in names}
    # Draw 0 is evaluate's (every map is map 0 of its call there); further draws only re-noise x_T
    # (the offset as first measured, with --noise shared --seed 0).
    def seeds(chunk, k):
        return [map_seed(cfg.pair_seed(p["id"]), 0) + (7_919 * k + 13 if k else 0) for p in chunk]
    trial = 0
    for start in range(0, len(pairs), args.batch):
        chunk = pairs[start : start + args.batch]
        inp = np.stack([ds.read(p, "input") for p in chunk])
        truth = np.stack([ds.read(p, "truth") for p in chunk])
        beliefs, firsts = [], []
        for comp in completers:
            if comp.model.cfg.spec.oneshot:  # no noise to draw, no chain: one pass is all its beliefs
                mine = [comp.first_step_beliefs(inp, seeds(chunk, 0))]
            else:  # (steps, B, L, H, W), each step averaged over the draws
                per_step = np.mean([comp.step_beliefs(inp, seeds(chunk, k), at) for k in range(args.draws)], axis=0)
                mine = list(per_step) + ([per_step.mean(0)] if args.step_mean else [])
            beliefs += mine
            firsts.append(mine[0])
        if args.mix:  # the mean of the models' (first listed step's) beliefs, each a distribution over every label
            beliefs.append(np.mean(firsts, axis=0))
        region = (inp == UNKNOWN) & (truth != UNKNOWN)
        for ck, belief in zip(names, beliefs):
            tallies[ck].counts += np.bincount(4 * group(truth[region]) + group(belief.argmax(1)[region]),
                                              minlength=16).reshape(4, 4)
            tallies[ck].add_obstacle_ious(belief, truth, region)
        for b, pair in enumerate(chunk):
            trials = goal_trials(inp[b], truth[b], ds.palette, cfg.goals)
            mpp = ds.metres_per_pixel(pair)[0]
            for ck, belief in zip(names, beliefs):
                tallies[ck].add_pair(belief[b], inp[b], truth[b], region[b], trials, mpp, ds.palette, cfg)
            for k, (name, lab) in enumerate(trials.items()):
                if args.png and (trial + k) % args.png_every == 0:
                    row = drawn.setdefault(trial + k, [labels_to_rgb(inp[b], ds.palette),
                                                       labels_to_rgb(truth[b], ds.palette), name])
                    for ck, belief in zip(names, beliefs):
                        row.append((belief[b, lab] * (inp[b] == UNKNOWN), truth[b] == lab,
                                    tallies[ck].hits[temperatures[0]][trial + k]))
            trial += len(trials)
    out["draws"] = args.draws
    out["models"] = {ck: t.summary() for ck, t in tallies.items()}
    if args.png:
        draw_trials(drawn, [ck.rstrip("/").split("/")[-1] for ck in names],
                    f"goal probability at the first step; hit = the pick at temperature {temperatures[0]:g}").save(args.png)
        out["png"] = args.png
    print(json.dumps(out, indent=2))


class Tally:
    """One model's counts over the split: true group x mode's group, and per goal trial the goal
    probability on the goal's unseen cells, elsewhere, its peak, and the pick's hit per temperature."""

    def __init__(self, temperatures: list[float], thresholds: list[float] = ()):
        self.counts = np.zeros((4, 4), np.int64)
        self.thresholds = list(thresholds)
        # Per pair: obstacle IoU of the mode (the argmax, evaluate's), then of each threshold.
        self.ious: dict[str, list[float]] = {"mode": [], **{f"{t:g}": [] for t in thresholds}} if thresholds else {}
        self.on_goal: list[float] = []
        self.elsewhere: list[float] = []
        self.peak: list[float] = []
        self.hits: dict[float, list[bool]] = {t: [] for t in temperatures}

    def add_obstacle_ious(self, beliefs, truth, region) -> None:
        """Per pair, evaluate's obstacle IoU (objects count as obstacles) of the mode and of each
        threshold on the belief's obstacle-or-object mass."""
        from plmd_cli.labelmap import OBSTACLE
        from plmd_cli.report.metrics import iou, obstacle_cells, obstacle_iou

        if not self.thresholds:
            return
        for belief, ref, reg in zip(beliefs, truth, region):
            self.ious["mode"].append(obstacle_iou(belief.argmax(0), ref, reg))
            mass = belief[OBSTACLE:].sum(0)  # OBSTACLE, then the categories: every label that blocks
            for t in self.thresholds:
                self.ious[f"{t:g}"].append(iou(mass >= t, obstacle_cells(ref), reg))

    def add_pair(self, belief, inp, truth, unseen, trials, mpp, palette, cfg) -> None:
        from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN
        from plmd_cli.report.evaluate import goal_hits

        for lab in trials.values():
            goal = unseen & (truth == lab)
            p = belief[lab]
            self.on_goal.append(p[goal].mean())
            self.elsewhere.append(p[unseen & ~goal].mean())
            self.peak.append(p[unseen].max())
        for t in self.hits:
            q = np.power(np.maximum(belief, 1e-12), 1.0 / t)
            cats = (q / q.sum(0))[CATEGORY_BASE : CATEGORY_BASE + palette.n] * (inp == UNKNOWN)
            self.hits[t] += goal_hits(None, trials, truth, palette, mpp, cfg, cats).values()

    def summary(self) -> dict:
        counts, on_goal, elsewhere = self.counts, np.array(self.on_goal), np.array(self.elsewhere)
        rows = counts[1:] / np.maximum(counts[1:].sum(1, keepdims=True), 1)
        return {"share_of_region": (counts[1:].sum(1) / counts.sum()).round(3).tolist(),
                "rows": rows.round(3).tolist(),
                "structure_accuracy": round(float(np.trace(counts[1:, 1:]) / counts.sum()), 3),
                "goal_trials": len(on_goal),
                "goal_lift": round(float(on_goal.mean() / elsewhere.mean()), 2),
                "goal_lift_median": round(float(np.median(on_goal / np.maximum(elsewhere, 1e-9))), 2),
                "goal_peak_probability": round(float(np.mean(self.peak)), 3),
                "goal_hit_by_temperature": {str(t): round(float(np.mean(v)), 3) for t, v in self.hits.items()},
                **({"obstacle_iou_by_threshold": {t: round(float(np.nanmean(v)), 3) for t, v in self.ious.items()}}
                   if self.ious else {})}


def draw_trials(drawn: dict, names: list[str], footer: str | None = None, scale: int = 2):
    """Rows (drawn[trial] = [input, truth, goal name, (probability, goal cells, hit or None) per
    model]): input, truth, each model's goal probability (grey, white = its largest) with the goal's
    true cells red; a caption names the goal and each model (with its hit or miss when given).
    Also used by goal_ceiling.py."""
    from PIL import Image, ImageDraw

    tiles, captions = [], []
    for trial in sorted(drawn):
        inp, truth, goal, *models = drawn[trial]
        row, cap = [inp, truth], [goal, "truth"]
        for (prob, goal_cells, hit), name in zip(models, names):
            grey = (255 * prob / max(float(prob.max()), 1e-6)).astype(np.uint8)
            img = np.repeat(grey[..., None], 3, axis=2)
            img[goal_cells] = (255, 0, 0)
            row.append(img)
            cap.append(name if hit is None else f"{name}: {'hit' if hit else 'miss'}")
        tiles.append(row)
        captions.append(cap)
    h, w = tiles[0][0].shape[:2]
    H, W, pad = h * scale, w * scale, 14
    canvas = Image.new("RGB", (len(tiles[0]) * (W + 4), len(tiles) * (H + pad) + pad), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for r, (row, cap) in enumerate(zip(tiles, captions)):
        for c, (img, text) in enumerate(zip(row, cap)):
            x, y = c * (W + 4), r * (H + pad)
            canvas.paste(Image.fromarray(img).resize((W, H), Image.NEAREST), (x, y + pad))
            draw.text((x + 2, y + 1), text[:40], fill=(0, 0, 0))
    if footer:
        draw.text((2, canvas.height - 12), footer, fill=(90, 90, 90))
    return canvas


if __name__ == "__main__":
    main()
