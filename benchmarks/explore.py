"""FBE coverage, map accuracy and collect throughput on procedural houses; prints one JSON document.

    .venv/bin/python benchmarks/explore.py [--houses 3] [--steps 500] [--collect-scenes 2]

- explored_fraction: share of each house's navigable cells explored after `--steps` FBE steps
  (target >= 0.85 at 500 steps);
- obstacle_iou: IoU of obstacle cells (obstacles + objects) of the built map against the house's
  true top-down map, over the cells the built map explored (target >= 0.8);
- pairs_per_min with 1 and 2 workers for `plmd collect` (same settings; the datasets must match);
- disk_mb_per_1000_pairs: bytes under pairs/ + manifest per 1,000 pairs.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plmd_cli.data.collect import CollectConfig, collect, explore_episode, load_ref  # noqa: E402
from plmd_cli.labelmap import CATEGORY_BASE, OBSTACLE, UNKNOWN, load_palette  # noqa: E402


def obstacle_iou(built: np.ndarray, truth: np.ndarray) -> float:
    seen = built != UNKNOWN
    a = ((built == OBSTACLE) | (built >= CATEGORY_BASE)) & seen
    b = ((truth == OBSTACLE) | (truth >= CATEGORY_BASE)) & seen
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


def open_doorways(scene, truth: np.ndarray) -> np.ndarray:
    from plmd_cli.labelmap import FREE

    out = truth.copy()
    out[(truth == OBSTACLE) & scene.floor & ~scene.obstacle] = FREE
    return out


def folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in (root / "pairs").iterdir()) + (root / "manifest.jsonl").stat().st_size


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--houses", type=int, default=3)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--collect-scenes", type=int, default=2)
    ap.add_argument("--collect-steps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    palette = load_palette("plmd")
    cfg = CollectConfig(scenes=args.houses, seed=args.seed, steps=args.steps, semantics="gt")
    per_house = []
    for i in range(args.houses):
        scene = load_ref(f"procedural:{args.seed + i}")
        t0 = time.perf_counter()
        mapper, _snaps, _start = explore_episode(cfg, scene, [args.seed, i, 0], set())
        dt = time.perf_counter() - t0
        built = mapper.labels()
        truth = scene.topdown_labels(palette)
        nav = scene.navigable
        per_house.append({
            "house": scene.name,
            "navigable_m2": round(float(nav.sum()) * scene.grid.metres_per_pixel ** 2, 1),
            "explored_fraction": round(float((mapper.explored & nav).sum() / nav.sum()), 4),
            "obstacle_iou": round(obstacle_iou(built, truth), 4),
            # the true map draws doorways closed (the lintel above them counts as an obstacle);
            # this variant reopens floor cells that have no obstacle at body height
            "obstacle_iou_doors_open": round(obstacle_iou(built, open_doorways(scene, truth)), 4),
            "ms_per_step": round(1000 * dt / args.steps, 1),
        })
        print(json.dumps(per_house[-1]), file=sys.stderr)

    throughput = {}
    sizes = {}
    manifests = {}
    with tempfile.TemporaryDirectory() as tmp:
        ccfg = CollectConfig(scenes=args.collect_scenes, seed=args.seed, steps=args.collect_steps)
        for workers in (1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            res = collect(ccfg, out, workers=workers)
            dt = time.perf_counter() - t0
            n = res["counts"]["train"] + res["counts"]["val"]
            throughput[str(workers)] = round(n / (dt / 60.0), 1)
            sizes[str(workers)] = folder_bytes(out) / max(1, n)
            manifests[str(workers)] = (out / "manifest.jsonl").read_bytes()
            print(f"workers={workers}: {n} pairs in {dt:.1f} s", file=sys.stderr)

    result = {
        "houses": args.houses,
        "steps": args.steps,
        "mean_explored_fraction": round(float(np.mean([h["explored_fraction"] for h in per_house])), 4),
        "mean_obstacle_iou": round(float(np.mean([h["obstacle_iou"] for h in per_house])), 4),
        "mean_obstacle_iou_doors_open": round(float(np.mean([h["obstacle_iou_doors_open"] for h in per_house])), 4),
        "per_house": per_house,
        "collect": {
            "scenes": args.collect_scenes,
            "steps": args.collect_steps,
            "resolution": 128,
            "pairs_per_min": throughput,
            "workers_1_and_2_identical": manifests["1"] == manifests["2"],
            "disk_mb_per_1000_pairs": round(sizes["1"] * 1000 / 1e6, 2),
        },
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
