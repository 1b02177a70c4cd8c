"""Tiny hand-built dataset folders in the plmd format (docs/dataset-format.md) for fast tests."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from plmd_cli.core.io import append_jsonl, atomic_write_json, sha256_file
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, load_palette, write_label_map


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
) -> Path:
    root = Path(root)
    pal = load_palette(palette)
    rng = np.random.default_rng(seed)
    manifest = root / "manifest.jsonl"
    counts = {"train": 0, "val": 0, "scenes_train": scenes_train, "scenes_val": scenes_val}
    for s in range(scenes_train + scenes_val):
        split = "train" if s < scenes_train else "val"
        truth = toy_house(res, rng, pal)
        target = truth.copy()
        target[:, res - 4 :] = UNKNOWN  # the explorer never reached the far edge
        for k in range(pairs_per_scene):
            observed = np.zeros((res, res), bool)
            cut = int(rng.integers(res // 4, res // 2)) + k * 3
            observed[:, :cut] = True
            inp = np.where(observed, target, UNKNOWN).astype(np.int16)
            pid = f"h{s:04d}_e00_t{25 * (k + 1):04d}_a0"
            files = {"input": inp, "target": target}
            if with_truth:
                files["truth"] = truth
            rec = {"id": pid, "split": split, "scene": f"house_{s:04d}", "episode": 0, "step": 25 * (k + 1),
                   "aug": 0, "observed_fraction": float((inp != UNKNOWN).mean()), "sha256": {}}
            for key, labels in files.items():
                rel = f"pairs/{pid}_{key}.png"
                write_label_map(root / rel, labels, pal)
                rec[key] = rel
                rec["sha256"][key] = sha256_file(root / rel)
            append_jsonl(manifest, rec)
            counts[split] += 1
    info = {"format": "plmd-dataset", "format_version": 1, "palette": pal.name, "palette_sha256": pal.sha256,
            "resolution": res, "metres_per_pixel": 0.1, "config": {"toy": True, "seed": seed}, "counts": counts,
            "manifest_sha256": sha256_file(manifest)}
    atomic_write_json(root / "dataset.json", info)
    return root


if __name__ == "__main__":  # pragma: no cover - handy for making docs examples by hand
    import sys

    print(json.dumps(str(write_toy_dataset(sys.argv[1]))))
