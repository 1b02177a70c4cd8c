"""How many hidden goals could a model find at best? A layout oracle on evaluate's goal trials; prints JSON.

    .venv/bin/python experiments/probes/goal_ceiling.py --data runs/data-h60 --split val --furnishings 32 \
        --png docs/evaluate/goal_ceiling.png

The embedded world draws a house's rooms first and its furniture after them (world/layout.py,
world/furnish.py), so a house's furniture can be redrawn with its rooms kept. For every house of
the split this redraws the furniture `--furnishings` times, renders each true top-down map, and
crops it like each pair (data/crop.py: the pair's view, around the episode's final map). The
**layout oracle** of a pair is then, per category, the share of those maps that put the category
on each cell: it knows the unseen rooms exactly (walls, doors, room types) and the placement rules,
but not where this house's furniture went. Its goals are picked as evaluate's probability goal
hits are (`report.evaluate.goal_hits` with the per-category probabilities, unknown cells only), on
the same trials and radius, so its hit rate is a ceiling in practice for a model that has to guess
the rooms as well (a model can beat it only by reading from the seen furniture where the unseen
furniture went). Also scored on the same trials:
- `walls`: the same, with the room types shuffled among the house's rooms in every redraw: it
  knows the unseen walls and doors but not which room is the bedroom;
- `walls_seen`: the types shuffled only among the rooms the pair's input shows no cell of: the
  seen rooms keep their types (a net can tell them from their furniture), so the types left
  over for the unseen rooms are known as a set, not which room has which;
- `truth`: the true map's own goal cells as the probability (what the pick rule loses when the
  answer is known: small objects, the radius).
Chance (a uniformly random in-house cell) is evaluate's `chance` row on the same pairs.

Every crop of the house's own true map is checked against the pair's stored truth; a dataset not
collected from the embedded procedural houses (or from other house options) is refused.

Measured 2026-12-22 (18 min for the 12 held-out houses on one thread, most of it `walls_seen`): the model card's "How many hidden goals
can be found at all" section.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--furnishings", type=int, default=32, help="redrawn furniture per house")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit-houses", type=int, help="the first N houses of the split only")
    ap.add_argument("--png", help="draw the oracle's goal probability for some trials here")
    ap.add_argument("--png-every", type=int, default=40, help="draw every n-th goal trial")
    args = ap.parse_args()

    from mode_confusion import draw_trials
    from plmd_cli.data.pairs import crop_like_pair
    from plmd_cli.data.store import open_dataset
    from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN, labels_to_rgb
    from plmd_cli.report.evaluate import EvaluateConfig, goal_hits, goal_trials
    from plmd_cli.report.oracle import LayoutOracle, house_seed

    ds = open_dataset(args.data)
    oracle = LayoutOracle(ds, args.furnishings, args.seed)  # refuses datasets not of the embedded houses
    cfg = EvaluateConfig(data=args.data)
    pal = ds.palette
    cats = CATEGORY_BASE + np.arange(pal.n)
    by_house: dict[str, list[dict]] = defaultdict(list)
    for rec in ds.split(args.split):
        by_house[rec["scene"]].append(rec)
    houses = sorted(by_house)[: args.limit_houses]
    hits: dict[str, list[bool]] = {k: [] for k in ("oracle", "walls", "walls_seen", "truth")}
    by_category: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    drawn, trial, start = {}, 0, time.time()
    for h, name in enumerate(houses):
        seed, house = house_seed(name), oracle.house(name)
        by_unseen: dict[tuple, list[np.ndarray]] = {}  # unseen rooms -> K redraws with their types shuffled
        for rec in by_house[name]:
            inp, truth = ds.read(rec, "input"), ds.read(rec, "truth")
            shares = oracle.shares(rec, truth)  # checks that the house reproduces the pair's truth
            final = oracle.final_map(rec)
            rooms, = crop_like_pair(ds, rec, [house.rooms], final)
            seen = set(np.unique(rooms[inp != UNKNOWN]).tolist()) - {0}
            unseen = tuple(i for i in range(house.room_count) if i + 1 not in seen)
            if unseen not in by_unseen:
                by_unseen[unseen] = [house.redraw(np.random.default_rng([args.seed, seed, k, 1, *unseen]), unseen)
                                     for k in range(args.furnishings)]
            seen_maps = np.stack(crop_like_pair(ds, rec, by_unseen[unseen], final))
            unknown = inp == UNKNOWN
            trials = goal_trials(inp, truth, pal, cfg.goals)
            if not trials:
                continue
            mpp = ds.metres_per_pixel(rec)[0]
            readouts = {"oracle": shares["layout_oracle"][cats], "walls": shares["walls_oracle"][cats],
                        "walls_seen": (seen_maps[:, None] == cats[None, :, None, None]).mean(0, dtype=np.float32),
                        "truth": (truth[None] == cats[:, None, None]).astype(np.float32)}
            for key, probs in readouts.items():
                got = goal_hits(None, trials, truth, pal, mpp, cfg, probs * unknown)
                hits[key] += got.values()
                for goal, hit in got.items():
                    by_category[key][goal].append(hit)
            for j, (goal, lab) in enumerate(trials.items()):
                if args.png and (trial + j) % args.png_every == 0:
                    drawn[trial + j] = [labels_to_rgb(inp, pal), labels_to_rgb(truth, pal), goal,
                                        (readouts["oracle"][lab - CATEGORY_BASE] * unknown, truth == lab, None)]
            trial += len(trials)
        print(f"house {h + 1}/{len(houses)} {name}: {trial} trials, {time.time() - start:.0f} s", flush=True,
              file=sys.stderr)
    out = {"data": args.data, "split": args.split, "houses": len(houses), "furnishings": args.furnishings,
           "goal_trials": len(hits["oracle"]), "hit_radius_m": cfg.hit_radius_m,
           "goal_hit": {k: round(float(np.mean(v)), 3) for k, v in hits.items()},
           "goal_hit_by_category": {k: {g: [round(float(np.mean(v)), 3), len(v)] for g, v in sorted(c.items())}
                                    for k, c in by_category.items()},
           "seconds": round(time.time() - start, 1)}
    if args.png and drawn:
        draw_trials(drawn, ["layout oracle"]).save(args.png)
        out["png"] = args.png
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    from plmd_cli.core.errors import PlmdError

    try:
        main()
    except PlmdError as err:  # a dataset the oracle cannot redraw: one sentence, not a traceback
        raise SystemExit(str(err)) from None
