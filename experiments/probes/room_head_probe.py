"""Probe: does learning the room type of every cell teach the one-shot net where unseen goals are?
Fine-tunes a oneshot checkpoint with an extra per-cell room-type head and prints JSON goal hits.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/probes/room_head_probe.py --room-weight 1 --threads 1
    OMP_NUM_THREADS=1 .venv/bin/python experiments/probes/room_head_probe.py --room-weight 0 --threads 1  # the control

Why: experiments/probes/goal_ceiling.py finds that knowing the unseen rooms exactly finds 0.68 of the held-out
goals, knowing their walls but not their types 0.31, while the nets find 0.16-0.19. Furniture covers
few cells; room types cover every in-house cell, a dense signal about what the unseen part of a house
is. The room types come from the embedded houses themselves (generate_house(seed): each cell's room,
re-cropped like each pair by data.pairs.crop_like_pair), cached in `<dataset>/cache/rooms-*.npy`.

Training: `--steps` batches of 8 (rot90 / flip augmented, truth supervision as the shipped model),
the net's cross-entropy on unknown cells plus `--room-weight` x a cross-entropy of the room head
(8 classes: outside + 7 room types) over every cell, at a constant `--lr`, no EMA; the control
(--room-weight 0) takes the same steps with the head untrained. Readouts per goal trial of every
`--val` set (evaluate's trials and 1 m hit): `softmax` (the net's class probabilities by
localize_probability: evaluate's goal hit (prob.)); `room_prior` (sum over room types of the head's
P(type | cell) x the category's density in rooms of that type on the training pairs); and their
product `softmax_x_room`.

Measured 2026-12-22: the model card's "A room-type head" section.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

from oneshot_probe import best_cell, category_probs, draw_batch, fine_tune, keep_observed, load_oneshot, widen
from plmd_cli.data.pairs import crop_like_pair
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.train import masked_cross_entropy
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN, read_label_map
from plmd_cli.report.evaluate import OBJECTNAV_GOALS, goal_trials
from plmd_cli.report.metrics import goal_hit

ROOM_TYPES = ("outside", "living room", "kitchen", "dining room", "bedroom", "bathroom", "office", "hallway")
READOUTS = ("softmax", "room_prior", "softmax_x_room")


def room_maps(pairs: LabelMapPairs) -> np.ndarray:
    """(N, R, R) uint8 room type (ROOM_TYPES index) of every cell of every pair, cached per dataset."""
    from plmd_cli.world.layout import generate_house
    from plmd_cli.world.sources import scene_from_house

    parts = []
    for ds in pairs.datasets:
        recs = [rec for d, rec in pairs.items if d is ds]
        path = ds.root / "cache" / f"rooms-{len(recs)}-{ds.meta['manifest_sha256'][:16]}-{recs[0]['split']}.npy"
        if path.exists():
            parts.append(np.load(path))
            continue
        out = np.zeros((len(recs), pairs.resolution, pairs.resolution), np.uint8)
        houses: dict[str, np.ndarray] = {}
        finals: dict[str, np.ndarray] = {}
        for k, rec in enumerate(recs):
            if rec["scene"] not in houses:
                house = generate_house(int(rec["scene"].rsplit("-", 1)[1]))
                scene = scene_from_house(house)
                lut = np.array([ROOM_TYPES.index(r.type) for r in house.rooms] + [0], np.int16)  # -1 -> outside
                houses[rec["scene"]] = lut[scene.room_map]
                print(f"rooms: {ds.root.name} {len(houses)} houses, {k}/{len(recs)} pairs", file=sys.stderr, flush=True)
            unit = rec["id"].split("_t")[0]
            if unit not in finals:
                finals[unit] = read_label_map(ds.root / "episodes" / unit / "final.png", ds.palette)
            # crop_like_pair pads with UNKNOWN (0), which is "outside" here too.
            out[k], = crop_like_pair(ds, rec, [houses[rec["scene"]]], finals[unit])
        np.save(path, out)
        parts.append(out)
    return np.concatenate(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default="checkpoints/oneshot-deep-h420")
    ap.add_argument("--train", default="runs/data-h60,runs/data-s120")
    ap.add_argument("--val", default="runs/data-h60:val,runs/data-new24:train", help="comma list of DATA:SPLIT")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--room-weight", type=float, default=1.0)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--limit", type=int, help="score the first N pairs of each --val set only")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    model = load_oneshot(args.checkpoint)
    pal, codec, unet = model.palette, model.codec, model.main_net.unet
    n, R = pal.n, len(ROOM_TYPES)
    forward = widen(model, R)

    train = LabelMapPairs(args.train, split="train", palette=pal, supervision="truth")
    rooms = room_maps(train)
    # Density of each category in rooms of each type over the training pairs' in-house cells: (R, n).
    density = np.zeros((R, n))
    for i in range(0, len(train), 7):
        target, _ = train.labels(i)
        for r in range(1, R):
            cells = rooms[i] == r
            if cells.any():
                density[r] += np.bincount(np.clip(target[cells] - CATEGORY_BASE, -1, n - 1) + 1, minlength=n + 1)[1:]
    area = np.array([sum(int((rooms[i] == r).sum()) for i in range(0, len(train), 7)) for r in range(R)])
    density /= np.maximum(area, 1)[:, None]

    def step_loss(g):
        _, labels = draw_batch(train, g, rooms)
        target, inp, room = labels[:, 0], labels[:, 1], labels[:, 2]
        logits, room_logits = forward(inp)
        loss = masked_cross_entropy(logits, codec.classes(target, "combined"), inp == UNKNOWN)
        return loss + args.room_weight * F.cross_entropy(room_logits, room) if args.room_weight else loss

    t0 = time.time()
    fine_tune(unet, args.steps, args.lr, step_loss)
    results = {}
    for spec in args.val.split(","):
        root, split = spec.rsplit(":", 1)
        val = LabelMapPairs(root, split=split, palette=pal)
        rows, room_acc = [], []
        with torch.inference_mode():
            for i, rec in enumerate(val.records[: args.limit]):
                _, inp = val.labels(i)
                ref, scale = val.datasets[0].read(rec, "truth"), rec["metres_per_pixel"]
                logits, room_logits = forward(torch.from_numpy(inp.astype(np.int64))[None])
                cat = category_probs(logits, inp, n)
                room_p = room_logits.softmax(1)[0].numpy()  # (R, H, W)
                prior = keep_observed(np.einsum("rhw,rc->chw", room_p, density), inp)
                for name, lab in goal_trials(inp, ref, pal, OBJECTNAV_GOALS).items():

                    def by_mass(p):
                        return best_cell(p, pal, name, scale)

                    picks = {"softmax": by_mass(cat), "room_prior": by_mass(prior), "softmax_x_room": by_mass(cat * prior)}
                    rows.append({"goal": name} | {r: bool(goal_hit(rc, ref, lab, scale)) for r, rc in picks.items()})
        val_rooms = room_maps(val)
        with torch.inference_mode():
            for i in range(0, len(val.records[: args.limit]), 5):
                _, inp = val.labels(i)
                _, room_logits = forward(torch.from_numpy(inp.astype(np.int64))[None])
                unseen = (inp == UNKNOWN) & (val_rooms[i] > 0)
                room_acc.append(float((room_logits[0].argmax(0).numpy() == val_rooms[i])[unseen].mean()))
        results[spec] = {"trials": len(rows),
                         "goal_hit": {r: round(float(np.mean([x[r] for x in rows])), 3) for r in READOUTS},
                         "hits": {r: [int(x[r]) for x in rows] for r in READOUTS},
                         "room_accuracy_unseen_in_house": round(float(np.nanmean(room_acc)), 3)}
    print(json.dumps({"checkpoint": args.checkpoint, "steps": args.steps, "room_weight": args.room_weight,
                      "lr": args.lr, "results": results, "seconds": round(time.time() - t0, 1)}))


if __name__ == "__main__":
    main()
