"""Test-time augmentation probe: does averaging a model's first-step belief over the 8 rotations and
flips of the input (each belief turned back before the mean) make better maps and goal picks?
Scores 1, 2, 4 and 8 views in one pass (`plmd evaluate --views N` scores one count per run).

The nets were trained on randomly rotated and flipped pairs, so each of the 8 views is an input
they know; their beliefs differ where the net is not equivariant, and the mean keeps what they
agree on. Scored exactly as `plmd evaluate` scores the posterior mode (score_prediction: PSNR,
IoU, mIoU, accuracy on the unknown in-house cells; probability goal hits), with the seed evaluate
gives each pair, so the "views 1" row reproduces evaluate's plmd_mode / oneshot row.

    .venv/bin/python experiments/probes/tta_probe.py --data runs/data-h60 --split val \
        --checkpoints checkpoints/plmd-deep-h420,checkpoints/oneshot-deep-h420 --out runs/tta.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--checkpoints", required=True, help="comma list of checkpoint folders")
    ap.add_argument("--views", default="1,2,4,8", help="comma list: score the mean over the first N of the 8 views")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from plmd_cli.data.store import open_dataset
    from plmd_cli.diffusion.complete import DIHEDRAL_VIEWS, Completer, decide_mode, map_seed
    from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN, labels_to_rgb
    from plmd_cli.report.evaluate import EvaluateConfig, aggregate, score_prediction
    from oneshot_probe import keep_observed  # this folder is on sys.path when this file runs

    ds = open_dataset(args.data)
    pairs = ds.split(args.split)[: args.limit]
    cfg = EvaluateConfig(data=args.data)
    counts = [int(v) for v in args.views.split(",")]
    names = args.checkpoints.split(",")
    completers = [Completer.load(ck, device="cpu", palette=ds.palette, precision=cfg.precision) for ck in names]
    variants = tuple(f"{ck.rstrip('/').split('/')[-1]}@{v}" for ck in names for v in counts)
    records = []
    t0 = time.time()
    for start in range(0, len(pairs), args.batch):
        chunk = pairs[start : start + args.batch]
        inp = np.stack([ds.read(p, "input") for p in chunk])
        truth = np.stack([ds.read(p, "truth") for p in chunk])
        seeds = [map_seed(cfg.pair_seed(p["id"]), 0) for p in chunk]
        beliefs = {}
        for ck, comp in zip(names, completers):
            per_view = comp.view_beliefs(inp, seeds, DIHEDRAL_VIEWS[: max(counts)])
            for v in counts:
                beliefs[f"{ck.rstrip('/').split('/')[-1]}@{v}"] = np.mean(per_view[:v], axis=0)
        for b, pair in enumerate(chunk):
            ref, x = truth[b], inp[b]
            region = (x == UNKNOWN) & (ref != UNKNOWN)
            mpp = ds.metres_per_pixel(pair)[0]
            rec = {"id": pair["id"], "scene": pair.get("scene"), "variants": {}}
            for name in variants:
                belief = beliefs[name][b]
                pred = decide_mode(x[None], belief[None])[0]
                probs = keep_observed(belief[CATEGORY_BASE : CATEGORY_BASE + ds.palette.n].copy(), x)
                rec["variants"][name] = score_prediction(pred, x, ref, labels_to_rgb(ref, ds.palette), region,
                                                         ds.palette, mpp, cfg, probs, "truth")
            records.append(rec)
        print(f"{len(records)}/{len(pairs)} pairs {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    out = {"data": args.data, "split": args.split, "pairs": len(records), "aggregates": aggregate(records, variants)}
    text = json.dumps(out, indent=1)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out | {"pairs_records": records}, fh)


if __name__ == "__main__":
    main()
