"""Seeded synthetic label-map pairs: floor plans with rooms, walls, doors and furniture blobs,
observed through exploration-like masks. Numpy only.

They are not a stand-in for maps collected in real scenes; they exist so the diffusion code can be
trained and tested end to end (and quickly) before or without `plmd collect`. `write_dataset`
writes exactly the dataset folder format of docs/dataset-format.md, so everything that reads
collected data reads these too.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from plmd_cli.data.store import DatasetWriter, PairImages
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, Palette, load_palette

# Furniture that goes together (indices into the `plmd` palette's SemExp order are looked up by name).
ROOM_KINDS = {
    "bedroom": ["bed", "chair", "tv"],
    "living": ["couch", "tv", "potted plant", "chair"],
    "kitchen": ["dining-table", "chair", "oven", "sink", "refrigerator"],
    "bathroom": ["toilet", "sink"],
}


@dataclass(frozen=True)
class SyntheticConfig:
    resolution: int = 64
    min_room: int = 0  # 0 = resolution // 5
    wall: int = 1
    door: int = 0  # door width; 0 = resolution // 12
    mask_radius: int = 0  # sensing radius of the fake explorer; 0 = resolution // 8
    mask_steps: int = 0  # random-walk length; 0 = resolution // 2


def _resolved(cfg: SyntheticConfig) -> SyntheticConfig:
    r = cfg.resolution
    return SyntheticConfig(
        resolution=r,
        min_room=cfg.min_room or max(4, r // 5),
        wall=cfg.wall,
        door=cfg.door or max(2, r // 12),
        mask_radius=cfg.mask_radius or max(2, r // 8),
        mask_steps=cfg.mask_steps or max(4, r // 2),
    )


def _category(palette: Palette, name: str) -> int | None:
    k = palette.find_category(name)
    return None if k is None else CATEGORY_BASE + k


def _split(rng, box, min_room, out):
    """Recursive binary space partition of an interior box into rooms."""
    r0, c0, r1, c1 = box
    h, w = r1 - r0, c1 - c0
    can_h, can_w = h >= 2 * min_room + 1, w >= 2 * min_room + 1
    if not (can_h or can_w) or (out and rng.random() < 0.15):
        out.append(box)
        return
    horizontal = can_h and (not can_w or (h > w if rng.random() < 0.8 else rng.random() < 0.5))
    if horizontal:
        cut = int(rng.integers(r0 + min_room, r1 - min_room))
        _split(rng, (r0, c0, cut, c1), min_room, out)
        _split(rng, (cut + 1, c0, r1, c1), min_room, out)
        out.append(("wall-h", cut, c0, c1))
    else:
        cut = int(rng.integers(c0 + min_room, c1 - min_room))
        _split(rng, (r0, c0, r1, cut), min_room, out)
        _split(rng, (r0, cut + 1, r1, c1), min_room, out)
        out.append(("wall-v", cut, r0, r1))


def synthetic_house(rng: np.random.Generator, palette: Palette, cfg: SyntheticConfig = SyntheticConfig()) -> np.ndarray:
    """One complete label map (int16, res x res): unknown outside, walls, doors, furniture."""
    cfg = _resolved(cfg)
    r = cfg.resolution
    labels = np.full((r, r), UNKNOWN, dtype=np.int16)
    margin = int(rng.integers(1, max(2, r // 10) + 1))
    r0, c0 = margin + int(rng.integers(0, 3)), margin + int(rng.integers(0, 3))
    r1, c1 = r - margin - int(rng.integers(0, 3)), r - margin - int(rng.integers(0, 3))
    labels[r0:r1, c0:c1] = OBSTACLE
    inner = (r0 + cfg.wall, c0 + cfg.wall, r1 - cfg.wall, c1 - cfg.wall)
    labels[inner[0] : inner[2], inner[1] : inner[3]] = FREE
    parts: list = []
    _split(rng, inner, cfg.min_room, parts)
    rooms = [p for p in parts if not isinstance(p[0], str)]
    for p in parts:
        if isinstance(p[0], str):
            kind, cut, a, b = p
            door_at = int(rng.integers(a, max(a + 1, b - cfg.door)))
            if kind == "wall-h":
                labels[cut, a:b] = OBSTACLE
                labels[cut, door_at : door_at + cfg.door] = FREE
            else:
                labels[a:b, cut] = OBSTACLE
                labels[door_at : door_at + cfg.door, cut] = FREE
    kinds = list(ROOM_KINDS)
    for room in rooms:
        _furnish(rng, labels, room, ROOM_KINDS[kinds[int(rng.integers(len(kinds)))]], palette)
    return labels


def _furnish(rng, labels, room, names, palette):
    rr0, cc0, rr1, cc1 = room
    h, w = rr1 - rr0, cc1 - cc0
    if h < 3 or w < 3:
        return
    for name in names:
        label = _category(palette, name)
        if label is None or rng.random() < 0.3:
            continue
        bh = int(rng.integers(1, max(2, h // 3) + 1))
        bw = int(rng.integers(1, max(2, w // 3) + 1))
        # Furniture stands against a wall half the time, as it does in real homes.
        if rng.random() < 0.5:
            r = rr0 if rng.random() < 0.5 else rr1 - bh
        else:
            r = int(rng.integers(rr0, max(rr0 + 1, rr1 - bh)))
        c = int(rng.integers(cc0, max(cc0 + 1, cc1 - bw)))
        labels[r : r + bh, c : c + bw] = label


def exploration_mask(rng: np.random.Generator, labels: np.ndarray, cfg: SyntheticConfig = SyntheticConfig()) -> np.ndarray:
    """Observed cells of a random walk through free space that senses a disc around itself."""
    cfg = _resolved(cfg)
    free = np.argwhere(labels == FREE)
    mask = np.zeros(labels.shape, dtype=bool)
    if len(free) == 0:
        return mask
    pos = free[int(rng.integers(len(free)))].astype(float)
    yy, xx = np.mgrid[: labels.shape[0], : labels.shape[1]]
    heading = rng.uniform(0, 2 * np.pi)
    steps = int(rng.integers(max(1, cfg.mask_steps // 4), cfg.mask_steps + 1))
    passable = labels != OBSTACLE
    for _ in range(steps):
        mask |= (yy - pos[0]) ** 2 + (xx - pos[1]) ** 2 <= cfg.mask_radius**2
        heading += rng.normal(0, 0.6)
        nxt = pos + 1.5 * np.array([np.sin(heading), np.cos(heading)])
        ri, ci = int(round(nxt[0])), int(round(nxt[1]))
        if 0 <= ri < labels.shape[0] and 0 <= ci < labels.shape[1] and passable[ri, ci] and labels[ri, ci] != UNKNOWN:
            pos = nxt
        else:
            heading += np.pi / 2
    return mask & (labels != UNKNOWN)


def synthetic_pair(rng: np.random.Generator, palette: Palette, cfg: SyntheticConfig = SyntheticConfig()):
    """(target, input) label grids: input = target where observed, unknown elsewhere."""
    target = synthetic_house(rng, palette, cfg)
    mask = exploration_mask(rng, target, cfg)
    return target, np.where(mask, target, UNKNOWN).astype(np.int16)


def write_dataset(
    out: str | os.PathLike,
    scenes: int = 8,
    pairs_per_scene: int = 4,
    palette: str | Palette = "plmd",
    cfg: SyntheticConfig = SyntheticConfig(),
    seed: int = 0,
    val_fraction: float = 0.25,
) -> Path:
    """Write a dataset folder (docs/dataset-format.md) of synthetic pairs; splits are by scene
    (the last `val_fraction` of the scenes are val). Written through the dataset store."""
    pal = load_palette(palette)
    config = {"source": "synthetic", "seed": seed, "scenes": scenes, "pairs_per_scene": pairs_per_scene, **asdict(cfg)}
    writer = DatasetWriter(out, config, pal)
    writer.open()
    n_val = int(round(scenes * val_fraction))
    units, scene_split = [], {}
    for s in range(scenes):
        split = "val" if s >= scenes - n_val else "train"
        scene, unit = f"synthetic_{s:04d}", f"syn{s:04d}"
        scene_rng = np.random.default_rng([seed, s])
        target = synthetic_house(scene_rng, pal, cfg)
        records = []
        for e in range(pairs_per_scene):
            mask = exploration_mask(scene_rng, target, cfg)
            inp = np.where(mask, target, UNKNOWN).astype(np.int16)
            pid = f"{unit}_e{e:02d}"
            rec = {"id": pid, "split": split, "scene": scene, "episode": e, "step": 0, "aug": 0,
                   "observed_fraction": round(float(mask.mean()), 4)}
            rec.update(writer.write_pair(pid, PairImages(inp, target, None)))
            records.append(rec)
        writer.finish_unit(unit, records)
        units.append(unit)
        scene_split[scene] = split
    writer.finalize(units, scene_split, cfg.resolution)
    return Path(out)
