"""`plmd collect --from-maps DIR`: saved label-map sequences -> the plmd dataset format.

Layout accepted (images: PNG/JPEG visual label maps in the palette, or .npy/.npz map tensors):

    DIR/<episode>/<snapshots...>            each episode folder is its own scene
    DIR/<scene>/<episode>/<snapshots...>    episodes grouped by scene (the split is by scene)

In an episode folder, `final.*` (or `target.*`, `gt.*`) is the complete map; without one, the
snapshot with the highest step is. Snapshots are ordered by the last number in their name (the
step), and `truth.*` is an optional true map that is cropped like the target. The crop, resize,
augmentation, pixel threshold and split are exactly those of `plmd collect`.
"""

from __future__ import annotations

import contextlib
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.pairs import snapshot_pairs, split_by_scene
from plmd_cli.data.store import DatasetWriter
from plmd_cli.labelmap import load_palette, read_label_map

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".npy", ".npz"}
FINAL_STEMS = {"final", "target", "gt", "full"}
TRUTH_STEMS = {"truth", "true", "scene"}


@dataclass(frozen=True)
class FromMapsConfig:
    source: str
    seed: int = 0
    resolution: int = 128
    palette: str = "plmd"
    augment: int = 1
    min_pixels: int = 100
    val_fraction: float = 0.2
    snap_colors: bool = False
    crop_margin: int = 2

    def to_dict(self) -> dict:
        return {"from_maps": True, **asdict(self)}


@dataclass(frozen=True)
class Episode:
    index: int
    scene: str
    episode: int
    folder: Path
    snapshots: tuple[tuple[int, Path], ...]  # (step, file), ascending
    final: Path
    truth: Path | None


def _images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
                  and not p.name.startswith("."))


def _step_of(p: Path, fallback: int) -> int:
    nums = re.findall(r"\d+", p.stem)
    return int(nums[-1]) if nums else fallback


def find_episodes(root: Path) -> list[Episode]:
    if not root.is_dir():
        raise PlmdError(f"--from-maps {root} is not a folder; give the folder that holds the episode folders.")
    try:
        subdirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    except OSError as e:
        raise PlmdError(f"--from-maps {root} cannot be read ({e.strerror}).") from None
    found: list[tuple[str, Path]] = []
    for d in subdirs:
        if _images(d):
            found.append((d.name, d))
        else:
            for e in sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith(".")):
                if _images(e):
                    found.append((d.name, e))
    if not found:
        raise PlmdError(f"--from-maps {root} holds no episode folders with label-map images "
                        "(expected DIR/<episode>/*.png or DIR/<scene>/<episode>/*.png).")
    episodes: list[Episode] = []
    per_scene: dict[str, int] = {}
    for scene, folder in found:
        files = _images(folder)
        final = next((p for p in files if p.stem.lower() in FINAL_STEMS), None)
        truth = next((p for p in files if p.stem.lower() in TRUTH_STEMS), None)
        snaps = sorted(((_step_of(p, i), p) for i, p in enumerate(files) if p not in (final, truth)),
                       key=lambda sp: (sp[0], sp[1].name))
        if final is None:
            if len(snaps) < 2:
                raise PlmdError(f"{folder} needs at least one snapshot and a final map (final.png, or a later snapshot).")
            final = snaps.pop()[1]
        if not snaps:
            raise PlmdError(f"{folder} has a final map but no snapshots to pair it with.")
        ep = per_scene.get(scene, 0)
        per_scene[scene] = ep + 1
        episodes.append(Episode(len(episodes), scene, ep, folder, tuple(snaps), final, truth))
    return episodes


def import_episode(cfg: FromMapsConfig, root: str, ep: Episode, split: str) -> dict:
    palette = load_palette(cfg.palette)
    writer = DatasetWriter(root, cfg.to_dict(), palette)
    unit = f"m{ep.index:04d}"

    def read(p: Path) -> np.ndarray:
        return read_label_map(p, palette, snap=cfg.snap_colors)

    target = read(ep.final)
    truth = read(ep.truth) if ep.truth is not None else None
    for name, arr in (("truth", truth),):
        if arr is not None and arr.shape != target.shape:
            raise PlmdError(f"{ep.truth} is {arr.shape[1]}x{arr.shape[0]} but {ep.final} is "
                            f"{target.shape[1]}x{target.shape[0]}; all maps of an episode must share a size.")
    records = []
    for step, path in ep.snapshots:
        snap = read(path)
        if snap.shape != target.shape:
            raise PlmdError(f"{path} is {snap.shape[1]}x{snap.shape[0]} but {ep.final} is "
                            f"{target.shape[1]}x{target.shape[0]}; all maps of an episode must share a size.")
        base = {"split": split, "scene": ep.scene, "episode": ep.episode,
                "source": str(path.relative_to(Path(cfg.source)))}
        records += snapshot_pairs(writer, unit, step, snap, target, truth, cfg, [cfg.seed, ep.index, step], base)
    writer.finish_unit(unit, records)
    return {"unit": unit, "pairs": len(records)}


def import_maps(cfg: FromMapsConfig, out, progress: Callable | None = None) -> dict:
    from plmd_cli.data.collect import _no_progress

    if not 8 <= cfg.resolution <= 2048:
        raise PlmdError(f"--resolution must lie in [8, 2048] (got {cfg.resolution}).")
    if cfg.augment < 1:
        raise PlmdError(f"--augment must be at least 1 (got {cfg.augment}).")
    palette = load_palette(cfg.palette)
    episodes = find_episodes(Path(cfg.source))
    scenes = sorted({e.scene for e in episodes})
    split = split_by_scene(scenes, cfg.seed, cfg.val_fraction)
    writer = DatasetWriter(out, cfg.to_dict(), palette)
    complete = writer.open()
    units = [f"m{e.index:04d}" for e in episodes]
    todo = [e for e, u in zip(episodes, units) if not writer.unit_done(u)]
    with (progress(len(units)) if progress else contextlib.nullcontext(_no_progress)) as advance:
        if len(units) > len(todo):
            advance(len(units) - len(todo), status="resumed")
        if not complete:
            for ep in todo:
                res = import_episode(cfg, str(out), ep, split[ep.scene])
                advance(1, status=f"{res['unit']}: {res['pairs']} pairs")
    meta = writer.finalize(units, split, cfg.resolution)
    return {"out": str(out), "counts": meta["counts"], "resumed_units": len(units) - len(todo),
            "ran_units": len(todo) if not complete else 0}
