"""Benchmark: goal localization on a 256x256 map and `evaluate` throughput; prints one JSON document.

    .venv/bin/python benchmarks/localize.py [--repeats 7] [--data DATA] [--checkpoint CKPT] [--pairs 16]

Localization: a seeded 256x256 map with three goal patches of different sizes plus scattered
goal pixels, timed end to end (HDBSCAN + scoring) as the median of --repeats calls after one
warm-up, with the default point cap and with no cap. Evaluation: pairs/s over --pairs val pairs
of DATA (default: a seeded synthetic dataset at 128x128 written to a temp folder), baselines
only, plus the model when --checkpoint is given.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, load_palette  # noqa: E402
from plmd_cli.localize import LocalizeConfig, localize  # noqa: E402
from plmd_cli.report.evaluate import BASELINES, EvaluateConfig, evaluate  # noqa: E402


def benchmark_map(size: int = 256, seed: int = 0) -> np.ndarray:
    pal = load_palette("plmd")
    bed = CATEGORY_BASE + pal.category_index("bed")
    rng = np.random.default_rng(seed)
    g = np.full((size, size), FREE, dtype=np.int16)
    g[:4, :] = g[-4:, :] = g[:, :4] = g[:, -4:] = OBSTACLE
    yy, xx = np.mgrid[:size, :size]
    for r, c, rad in ((70, 60, 28), (180, 190, 16), (200, 50, 8)):  # ~2460 + 800 + 200 px
        g[(yy - r) ** 2 + (xx - c) ** 2 <= rad**2] = bed
    pts = rng.integers(0, size, size=(300, 2))
    g[pts[:, 0], pts[:, 1]] = bed
    return g


def time_localize(labels, cfg: LocalizeConfig, repeats: int) -> dict:
    localize(labels, "plmd", "bed", (128, 128), config=cfg)  # warm-up: imports, caches
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        res = localize(labels, "plmd", "bed", (128, 128), config=cfg)
        times.append(time.perf_counter() - t)
    return {"median_ms": 1000 * statistics.median(times), "min_ms": 1000 * min(times),
            "goal_pixels": res.goal_pixels, "clusters": len(res.candidates),
            "best_rc": [res.best.row, res.best.col] if res.best else None}


def make_data(root: Path, pairs: int) -> Path:
    try:
        from plmd_cli.data.synthetic import SyntheticConfig, write_dataset

        scenes = max(8, 2 * ((pairs + 3) // 4) + 4)
        return write_dataset(root, scenes=scenes, pairs_per_scene=4, cfg=SyntheticConfig(resolution=128),
                             seed=0, val_fraction=0.5)
    except ImportError:  # the synthetic generator is not there: hand-built toy houses
        from tests.report.toydata import write_toy_dataset

        return write_toy_dataset(root, scenes_train=pairs // 2 + 4, scenes_val=pairs // 2 + 1, res=128)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--data", type=Path)
    ap.add_argument("--checkpoint", type=Path)
    ap.add_argument("--pairs", type=int, default=16)
    args = ap.parse_args()

    labels = benchmark_map()
    out = {
        "localize_256": {
            "default_cap": {"max_points": LocalizeConfig().max_points, **time_localize(labels, LocalizeConfig(), args.repeats)},
            "no_cap": time_localize(labels, LocalizeConfig(max_points=10**9), args.repeats),
        }
    }
    with tempfile.TemporaryDirectory() as tmp:
        data = args.data or make_data(Path(tmp) / "data", args.pairs)
        for name, variants, ckpt in (("baselines", BASELINES, None), ("model", ("plmd",), args.checkpoint)):
            if name == "model" and ckpt is None:
                continue
            cfg = EvaluateConfig(data=str(data), checkpoint=str(ckpt) if ckpt else None, variants=variants,
                                 limit=args.pairs, examples=0)
            # Warm-up on one pair (imports, torch init) so pairs/s measures steady state.
            evaluate(EvaluateConfig(data=cfg.data, checkpoint=cfg.checkpoint, variants=variants, limit=1, examples=0),
                     Path(tmp) / f"warm-{name}")
            doc = evaluate(cfg, Path(tmp) / f"run-{name}")
            out[f"evaluate_{name}"] = {"pairs": doc["timing"]["pairs_computed"], "resolution": doc["dataset"]["resolution"],
                                       "pairs_per_s": doc["timing"]["pairs_per_s"], "variants": list(variants)}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
