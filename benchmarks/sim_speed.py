"""Embedded simulator speed; prints one JSON document.

    .venv/bin/python benchmarks/sim_speed.py [--houses 3] [--steps 300] [--threads 1]

- build_s: generate_house + scene_from_house (mesh, navigable grid, view points) per house;
- steps_per_s at 160x120 and 640x480: EmbeddedSimulator.step with RGB + depth + semantic +
  instance frames (ground-truth semantics and with the segmentation noise model), single process,
  a fixed action cycle (forward, forward, turn_left, forward, turn_right, look_down, look_up).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--houses", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1, help="numpy/BLAS threads (1 = one core)")
    args = ap.parse_args()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(args.threads)

    import numpy as np

    from plmd_cli.world import EmbeddedSimulator, SegmentationNoise, generate_house, scene_from_house
    from plmd_cli.world.types import SensorSpec

    cycle = ["move_forward", "move_forward", "turn_left", "move_forward", "turn_right", "look_down", "look_up"]
    builds, scenes = [], []
    for seed in range(args.houses):
        t = time.perf_counter()
        scene = scene_from_house(generate_house(seed))
        builds.append(time.perf_counter() - t)
        scenes.append(scene)
    result = {"cpu": platform.processor() or platform.machine(), "threads": args.threads, "houses": args.houses,
              "build_s": {"mean": round(float(np.mean(builds)), 3), "max": round(float(np.max(builds)), 3)},
              "triangles_mean": int(np.mean([len(s.triangles) for s in scenes]))}
    for w, h, steps in ((160, 120, args.steps), (640, 480, max(20, args.steps // 10))):
        for label, seg in (("gt", None), ("noisy", SegmentationNoise())):
            rates = []
            for scene in scenes:
                sim = EmbeddedSimulator(SensorSpec(width=w, height=h), segmentation=seg, seed=0)
                sim.reset(scene, scene.sample_start(np.random.default_rng(0)))
                t = time.perf_counter()
                for i in range(steps):
                    sim.step(cycle[i % len(cycle)])
                rates.append(steps / (time.perf_counter() - t))
            result[f"steps_per_s_{w}x{h}_{label}"] = round(float(np.mean(rates)), 1)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
