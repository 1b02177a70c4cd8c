"""Tiny hand-built dataset folders in the plmd format (docs/dataset-format.md) for fast tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from plmd_cli.data.store import DatasetWriter, PairImages
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, load_palette


def toy_house(res: int, rng: np.random.Generator, palette) -> np.ndarray:
    """Walls around the edge, one inner wall with a door, a bed and two chairs."""
    g = np.full((res, res), FREE, dtype=np.int16)
    g[:2, :] = g[-2:, :] = g[:, :2] = g[:, -2:] = OBSTACLE
    c = int(rng.integers(res // 3, 2 * res // 3))
    g[:, c : c + 2] = OBSTACLE
    door = int(rng.integers(3, res - 9))
    g[door : door + 6, c : c + 2] = FREE
    bed = CATEGORY_BASE + palette.category_index("bed")
    chair = CATEGORY_BASE + palette.category_index("chair")
    side = int(rng.integers(0, 2))  # the bed is left or right of the wall
    r0 = int(rng.integers(3, res - 10))
    c0 = int(rng.integers(3, max(4, c - 8))) if side == 0 else int(rng.integers(c + 3, res - 9))
    g[r0 : r0 + 6, c0 : c0 + 5] = bed
    for _ in range(2):
        r, cc = int(rng.integers(3, res - 6)), int(rng.integers(3, res - 6))
        if (g[r : r + 3, cc : cc + 3] == FREE).all():
            g[r : r + 3, cc : cc + 3] = chair
    return g


def write_toy_dataset(
    root: str | Path,
    scenes_train: int = 4,
    scenes_val: int = 2,
    pairs_per_scene: int = 2,
    res: int = 32,
    palette: str = "plmd",
    with_truth: bool = True,
    seed: int = 0,
    metres_per_pixel: float = 0.1,
) -> Path:
    """A dataset folder written through the store: toy houses whose targets miss the far edge."""
    pal = load_palette(palette)
    rng = np.random.default_rng(seed)
    writer = DatasetWriter(root, {"toy": True, "seed": seed}, pal)
    writer.open()
    units, scene_split = [], {}
    for s in range(scenes_train + scenes_val):
        split = "train" if s < scenes_train else "val"
        truth = toy_house(res, rng, pal)
        target = truth.copy()
        target[:, res - 4 :] = UNKNOWN  # the explorer never reached the far edge
        unit, records = f"h{s:04d}_e00", []
        for k in range(pairs_per_scene):
            observed = np.zeros((res, res), bool)
            cut = int(rng.integers(res // 4, res // 2)) + k * 3
            observed[:, :cut] = True
            inp = np.where(observed, target, UNKNOWN).astype(np.int16)
            pid = f"{unit}_t{25 * (k + 1):04d}_a0"
            rec = {"id": pid, "split": split, "scene": f"house_{s:04d}", "episode": 0, "step": 25 * (k + 1),
                   "aug": 0, "observed_fraction": float((inp != UNKNOWN).mean()), "metres_per_pixel": metres_per_pixel}
            rec.update(writer.write_pair(pid, PairImages(inp, target, truth if with_truth else None)))
            records.append(rec)
        writer.finish_unit(unit, records)
        units.append(unit)
        scene_split[f"house_{s:04d}"] = split
    writer.finalize(units, scene_split, res)
    return Path(root)


if __name__ == "__main__":  # pragma: no cover - handy for making docs examples by hand
    import sys

    print(json.dumps(str(write_toy_dataset(sys.argv[1]))))
