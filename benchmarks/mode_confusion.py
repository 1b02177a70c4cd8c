"""Where a model's first-step belief goes wrong on a dataset's unseen in-house cells; prints JSON.

    .venv/bin/python benchmarks/mode_confusion.py --data runs/data-h60 \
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
`--png` draws every `--png-every`-th goal trial: input, truth, then each model's goal probability
(white = the map's largest) with the goal's true cells in red and the pick's hit or miss at tau = 1.
Measured on 2026-12-15 (val split of runs/data-h60): the model card's fine-tuning and end-share
sections.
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
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--png", help="draw some goal trials with each model's goal probability here")
    ap.add_argument("--png-every", type=int, default=60, help="draw every n-th goal trial")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from plmd_cli.data.store import open_dataset
    from plmd_cli.diffusion.complete import Completer, map_seed
    from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, labels_to_rgb
    from plmd_cli.report.evaluate import EvaluateConfig, goal_hits, goal_trials

    def group(labels: np.ndarray) -> np.ndarray:
        return np.select([labels == UNKNOWN, labels == FREE, labels == OBSTACLE], [0, 1, 2], 3)

    ds = open_dataset(args.data)
    pairs = ds.split(args.split)
    cfg = EvaluateConfig(data=args.data)
    temperatures = [float(t) for t in args.temperatures.split(",")]
    out = {"data": args.data, "split": args.split, "pairs": len(pairs), "rows": GROUPS[1:], "columns": GROUPS, "models": {}}
    drawn: dict[int, list] = {}  # goal trial number -> [input, truth, goal name, (probability, hit) per model]
    for ck in args.checkpoints.split(","):
        comp = Completer.load(ck, device="cpu", palette=ds.palette, precision=cfg.precision)
        counts = np.zeros((4, 4), np.int64)
        on_goal, elsewhere, peak = [], [], []
        hits: dict[float, list[bool]] = {t: [] for t in temperatures}
        trial = 0
        for start in range(0, len(pairs), args.batch):
            chunk = pairs[start : start + args.batch]
            inp = np.stack([ds.read(p, "input") for p in chunk])
            truth = np.stack([ds.read(p, "truth") for p in chunk])
            # Evaluate completes one map per call: every map is map 0 of its call.
            belief = comp.first_step_beliefs(inp, [map_seed(cfg.seed, 0)] * len(chunk))
            region = (inp == UNKNOWN) & (truth != UNKNOWN)
            np.add.at(counts, (group(truth[region]), group(belief.argmax(1)[region])), 1)
            for b, pair in enumerate(chunk):
                unseen = region[b]
                trials = goal_trials(inp[b], truth[b], ds.palette, cfg.goals)
                for lab in trials.values():
                    goal = unseen & (truth[b] == lab)
                    p = belief[b, lab]
                    on_goal.append(p[goal].mean())
                    elsewhere.append(p[unseen & ~goal].mean())
                    peak.append(p[unseen].max())
                mpp = ds.metres_per_pixel(pair)[0]
                for t in temperatures:
                    q = np.power(np.maximum(belief[b], 1e-12), 1.0 / t)
                    cats = (q / q.sum(0))[CATEGORY_BASE : CATEGORY_BASE + ds.palette.n] * (inp[b] == UNKNOWN)
                    hits[t] += goal_hits(None, trials, truth[b], ds.palette, mpp, cfg, cats).values()
                for name, lab in trials.items():
                    if args.png and trial % args.png_every == 0:
                        row = drawn.setdefault(trial, [labels_to_rgb(inp[b], ds.palette),
                                                       labels_to_rgb(truth[b], ds.palette), name])
                        row.append((belief[b, lab] * (inp[b] == UNKNOWN), truth[b] == lab, hits[temperatures[0]][trial]))
                    trial += 1
        on_goal, elsewhere = np.array(on_goal), np.array(elsewhere)
        rows = counts[1:] / np.maximum(counts[1:].sum(1, keepdims=True), 1)
        out["models"][ck] = {"share_of_region": (counts[1:].sum(1) / counts.sum()).round(3).tolist(),
                             "rows": rows.round(3).tolist(),
                             "structure_accuracy": round(float(np.trace(counts[1:, 1:]) / counts.sum()), 3),
                             "goal_trials": len(on_goal),
                             "goal_lift": round(float(on_goal.mean() / elsewhere.mean()), 2),
                             "goal_lift_median": round(float(np.median(on_goal / np.maximum(elsewhere, 1e-9))), 2),
                             "goal_peak_probability": round(float(np.mean(peak)), 3),
                             "goal_hit_by_temperature": {str(t): round(float(np.mean(v)), 3) for t, v in hits.items()}}
    if args.png:
        draw_trials(drawn, [ck.rstrip("/").split("/")[-1] for ck in args.checkpoints.split(",")], temperatures[0]).save(args.png)
        out["png"] = args.png
    print(json.dumps(out, indent=2))


def draw_trials(drawn: dict, names: list[str], temperature: float, scale: int = 2):
    """Rows: input, truth, each model's goal probability (grey, white = its largest) with the goal's
    true cells red; a caption names the goal and each model's hit or miss."""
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
            cap.append(f"{name}: {'hit' if hit else 'miss'}")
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
    draw.text((2, canvas.height - 12), f"goal probability at the first step; hit = the pick at temperature {temperature:g}",
              fill=(90, 90, 90))
    return canvas


if __name__ == "__main__":
    main()
