"""Navigation cost with and without PLMD, and the IIN matcher's calibration; prints one JSON document.

    .venv/bin/python benchmarks/navigate.py [--task on] [--strategy fbe] [--episodes 5] [--steps 100]
    .venv/bin/python benchmarks/navigate.py --out runs/bench-nav      # also writes benchmark.json for plmd report
    .venv/bin/python benchmarks/navigate.py --calibrate-iin [--houses 300-303]

Throughput: the same held-out episodes run twice in this process, once by the strategy alone and
once with the PLMD assist (Diffuse@[start, every], T sampling steps). Reported per run:
episodes_per_min, mean wall seconds per episode, and with PLMD its share of the wall time
(plmd_share = PLMD seconds / wall seconds) and the extra wall time over the run without it
(extra_wall = wall_plmd / wall_base - 1). The paper reports PLMD shares of 10-21 % (A.8); the
issue's target is at most 15 % extra at T = 100. The two runs can take different paths (a PLMD
candidate changes where the robot goes), so extra_wall mixes PLMD's own cost with a change in
episode length; plmd_share does not. Run it on a quiet machine, with OMP_NUM_THREADS set.

--calibrate-iin: for goal instances of the six HM3D categories in training houses (never the
navigation houses), match each instance's goal image (plmd_cli.nav.goals.choose_goal_camera)
against views rendered near its goal camera ("near"), from its view points ("view points"), and
from the view points of the other instances of its category ("other instances"), through the
agent's noisy segmentation; prints the percentiles of the homography inlier counts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plmd_cli.nav.config import AssistConfig, NavConfig


def _houses(text: str) -> tuple[int, ...]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return tuple(out)


def _machine() -> dict:
    from plmd_cli.core.provenance import machine

    return machine() | {"omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


def throughput(args) -> dict:
    from plmd_cli.diffusion.config import default_checkpoint_dir
    from plmd_cli.nav.episode import run_episode
    from plmd_cli.nav.generate import EpisodeSpec, generate_episodes

    spec = EpisodeSpec(task=args.task, num_episodes=args.episodes, seed=args.seed, houses=_houses(args.houses))
    episodes, _goals = generate_episodes(spec)
    config = NavConfig(task=args.task, strategy=args.strategy)
    start, every = (int(v) for v in args.diffuse.split(","))
    assist = AssistConfig(checkpoint=args.checkpoint or str(default_checkpoint_dir()), diffuse=(start, every),
                          steps=args.steps)
    if args.warmup:  # load the model and touch every code path once, outside the timings
        run_episode(episodes[0], NavConfig(task=args.task, strategy=args.strategy, max_steps=start + 1), assist, args.seed)
    results, base_wall = [], None
    for use in (None, assist):
        t0 = time.perf_counter()
        recs = [run_episode(ep, config, use, args.seed) for ep in episodes]
        wall = time.perf_counter() - t0
        entry = {"task": args.task, "strategy": args.strategy, "plmd": use is not None, "episodes": len(recs),
                 "episodes_per_min": round(60.0 * len(recs) / wall, 3), "wall_s_per_episode": round(wall / len(recs), 3),
                 "steps_per_episode": round(float(np.mean([r["steps"] for r in recs])), 1),
                 "sr": round(float(np.mean([r["success"] for r in recs])), 3),
                 "spl": round(float(np.mean([r["spl"] for r in recs])), 3)}
        if use is not None:
            plmd_s = sum(r["plmd_s"] for r in recs)
            calls = sum(r["plmd_calls"] for r in recs)
            entry.update({"diffusion_steps": args.steps, "diffuse": [start, every], "plmd_calls": calls,
                          "plmd_s_per_call": round(plmd_s / calls, 3) if calls else None,
                          "plmd_share": round(plmd_s / wall, 4), "extra_wall": round(wall / base_wall - 1.0, 4)})
        else:
            base_wall = wall
        results.append(entry)
    return {"format": "plmd-benchmark", "format_version": 1, "benchmark": "navigate", "machine": _machine(),
            "scene_set": spec.scene_set(), "checkpoint": assist.checkpoint, "results": results}


def calibrate_iin(args) -> dict:
    from plmd_cli import world
    from plmd_cli.labelmap import load_palette
    from plmd_cli.nav.config import HM3D_GOALS, IinConfig
    from plmd_cli.nav.goals import choose_goal_camera
    from plmd_cli.nav.matching import GoalMatcher
    from plmd_cli.world.embedded import render
    from plmd_cli.world.types import Pose

    palette = load_palette("plmd")
    goals = {palette.categories[palette.category_index(g)] for g in HM3D_GOALS}
    cfg = IinConfig()
    seg = world.SegmentationNoise()
    rng = np.random.default_rng(args.seed)
    scores: dict[str, list[int]] = {"near": [], "view points": [], "other instances": []}
    for seed in _houses(args.houses):
        scene = world.scene_from_house(world.generate_house(seed))
        by_cat: dict[str, list] = {}
        for ins in scene.instances:
            if ins.category in goals and ins.view_points:
                by_cat.setdefault(ins.category, []).append(ins)
        for cat, instances in by_cat.items():
            k = scene.categories.index(cat)
            for ins in instances:
                cam = choose_goal_camera(scene, ins.id, rng)
                image, _depth, sem, inst = render(scene, cam.pose)
                matcher = GoalMatcher(image, seg.apply(sem, inst, scene, rng) == k, cfg)

                def score(pose, key, scene=scene, matcher=matcher, k=k):
                    rgb, d, s, i = render(scene, pose)
                    scores[key].append(matcher.match(rgb, (seg.apply(s, i, scene, rng) == k) & (d > 0)).inliers)

                for _ in range(4):
                    dx, dy = rng.uniform(-0.6, 0.6, 2)
                    p = Pose(cam.x + dx, cam.y + dy, cam.heading + rng.uniform(-0.4, 0.4), 0.0)
                    if scene.is_navigable(p.x, p.y):
                        score(p, "near")
                for vp in ins.view_points[:: max(1, len(ins.view_points) // 4)]:
                    score(vp, "view points")
                for other in instances:
                    if other.id != ins.id:
                        for vp in other.view_points[:: max(1, len(other.view_points) // 3)]:
                            score(vp, "other instances")
    pct = (10, 25, 50, 75, 90, 95, 99)
    return {"benchmark": "iin-calibration", "houses": args.houses, "machine": _machine(),
            "thresholds": {"strong": cfg.strong_inliers, "medium": cfg.medium_inliers, "weak": cfg.weak_inliers},
            "inliers": {k: {"n": len(v), "percentiles": dict(zip(map(str, pct), np.percentile(v, pct).round(1).tolist())),
                            "max": int(max(v)) if v else None} for k, v in scores.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="on")
    ap.add_argument("--strategy", default="fbe")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--steps", type=int, default=100, help="PLMD sampling steps T")
    ap.add_argument("--diffuse", default="100,50")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--houses", default=None, help="house seeds (default 5000-5019; --calibrate-iin: 300-303)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-warmup", dest="warmup", action="store_false")
    ap.add_argument("--calibrate-iin", action="store_true")
    ap.add_argument("--out", default=None, help="folder for benchmark.json (read by plmd report)")
    args = ap.parse_args()
    args.houses = args.houses or ("300-303" if args.calibrate_iin else "5000-5019")
    doc = calibrate_iin(args) if args.calibrate_iin else throughput(args)
    text = json.dumps(doc, indent=2)
    if args.out and not args.calibrate_iin:
        from plmd_cli.core.io import atomic_write_text

        atomic_write_text(Path(args.out) / "benchmark.json", text + "\n")
    print(text)


if __name__ == "__main__":
    main()
