"""`plmd collect --from-maps DIR`: saved label-map sequences -> the plmd dataset format.

Layout accepted (images: PNG/JPEG visual label maps in the palette, or .npy/.npz map arrays in
any layout of plmd_cli.labelmap.layouts: plmd tensors, SemExp / PONI one-hot maps, JSON layouts):

    DIR/<episode>/<snapshots...>            each episode folder is its own scene
    DIR/<scene>/<episode>/<snapshots...>    episodes grouped by scene (the split is by scene)

In an episode folder, `final.*` (or `target.*`, `gt.*`) is the complete map; without one, the
snapshot with the highest step is. Snapshots are ordered by the last number in their name (the
step), and `truth.*` is an optional true map that is cropped like the target. The crop, resize,
augmentation, pixel threshold and split are exactly those of `plmd collect`; `val_scenes`
(--split-file) names the held-out scenes instead of a seeded 8:2 draw.

Map scale: each pair records its metres_per_pixel (crop side x cell size / resolution) when the
episode's cell size is known. The most specific statement wins: the final map's own
`metres_per_pixel` (.npz), then the nearest `scale.json` ({"metres_per_pixel": 0.05}) in the
episode folder, its scene folder or DIR, then --metres-per-pixel, then the layout's cell size
(semexp16 / poni: 5 cm). Episodes without any record no scale, and evaluate refuses to score
their goal hits.
"""

from __future__ import annotations

import contextlib
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.pairs import snapshot_pairs, split_by_names, split_by_scene
from plmd_cli.data.store import DatasetWriter
from plmd_cli.labelmap import load_palette
from plmd_cli.world.topdown_layers import read_map_labels

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".npy", ".npz"}
FINAL_STEMS = {"final", "target", "gt", "full"}
TRUTH_STEMS = {"truth", "true", "scene"}
SCALE_FILE = "scale.json"
LATE_FIELDS = ("layout", "metres_per_pixel", "val_scenes")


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
    # Added later: recorded only when set, so older collections keep their config and resume.
    layout: str | None = None  # layout of .npy/.npz maps (None: detected per file)
    metres_per_pixel: float | None = None  # cell size of maps that state none (see the module doc)
    val_scenes: tuple[str, ...] | None = None  # held-out scene names (--split-file)

    def to_dict(self) -> dict:
        d = {"from_maps": True, **asdict(self)}
        for key in LATE_FIELDS:
            if d[key] is None:
                del d[key]
        return d


@dataclass(frozen=True)
class Episode:
    index: int
    scene: str
    episode: int
    folder: Path
    snapshots: tuple[tuple[int, Path], ...]  # (step, file), ascending
    final: Path
    truth: Path | None
    folder_scale: tuple[float, str] | None = None  # (metres per pixel, the scale.json it came from)


def _images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
                  and not p.name.startswith("."))


def _step_of(p: Path, fallback: int) -> int:
    nums = re.findall(r"\d+", p.stem)
    return int(nums[-1]) if nums else fallback


def read_scale_file(folder: Path) -> tuple[float, str] | None:
    """(metres_per_pixel, path) of `folder/scale.json`, or None when the folder has none."""
    path = folder / SCALE_FILE
    if not path.is_file():
        return None
    try:
        value = json.loads(path.read_text(encoding="utf-8"))["metres_per_pixel"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise PlmdError(f"{path} is not a scale file ({type(e).__name__}); write {{\"metres_per_pixel\": 0.05}} in it.") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.001 <= value <= 1.0:
        raise PlmdError(f"{path}: metres_per_pixel must be a cell size in metres (0.001-1, SemExp uses 0.05), got {value!r}.")
    return float(value), str(path)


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
    root_scale = read_scale_file(root)
    for scene, folder in found:
        scene_scale = read_scale_file(root / scene) if folder != root / scene else None
        folder_scale = read_scale_file(folder) or scene_scale or root_scale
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
        episodes.append(Episode(len(episodes), scene, ep, folder, tuple(snaps), final, truth, folder_scale))
    return episodes


def episode_scale(cfg: FromMapsConfig, ep: Episode, final) -> tuple[float | None, str]:
    """The episode's cell size and where it came from (the module doc gives the order)."""
    if final.scale_source == "file":
        return final.metres_per_pixel, str(ep.final)
    if ep.folder_scale is not None:
        return ep.folder_scale
    if cfg.metres_per_pixel is not None:
        return cfg.metres_per_pixel, "--metres-per-pixel"
    if final.metres_per_pixel is not None:
        return final.metres_per_pixel, f"layout {final.layout}"
    return None, "none"


def import_episode(cfg: FromMapsConfig, root: str, ep: Episode, split: str) -> dict:
    palette = load_palette(cfg.palette)
    writer = DatasetWriter(root, cfg.to_dict(), palette)
    unit = f"m{ep.index:04d}"
    unmapped: dict[str, int] = {}

    def read(p: Path):
        m = read_map_labels(p, palette, layout=cfg.layout, snap=cfg.snap_colors)
        for name, cells in m.unmapped.items():
            unmapped[name] = unmapped.get(name, 0) + cells
        return m

    final = read(ep.final)
    target = final.labels
    scale, scale_from = episode_scale(cfg, ep, final)
    truth = read(ep.truth).labels if ep.truth is not None else None
    if truth is not None and truth.shape != target.shape:
        raise PlmdError(f"{ep.truth} is {truth.shape[1]}x{truth.shape[0]} but {ep.final} is "
                        f"{target.shape[1]}x{target.shape[0]}; all maps of an episode must share a size.")
    records = []
    for step, path in ep.snapshots:
        m = read(path)
        snap = m.labels
        if snap.shape != target.shape:
            raise PlmdError(f"{path} is {snap.shape[1]}x{snap.shape[0]} but {ep.final} is "
                            f"{target.shape[1]}x{target.shape[0]}; all maps of an episode must share a size.")
        if m.scale_source == "file" and final.scale_source == "file" and m.metres_per_pixel != final.metres_per_pixel:
            raise PlmdError(f"{path} states {m.metres_per_pixel} m per cell but {ep.final} {final.metres_per_pixel}; "
                            "all maps of an episode must share a cell size.")
        base = {"split": split, "scene": ep.scene, "episode": ep.episode,
                "source": str(path.relative_to(Path(cfg.source)))}
        records += snapshot_pairs(writer, unit, step, snap, target, truth, cfg, [cfg.seed, ep.index, step], base, scale)
    writer.finish_unit(unit, records)
    return {"unit": unit, "pairs": len(records), "metres_per_pixel": scale, "scale_source": scale_from,
            "unmapped": unmapped}


def import_maps(cfg: FromMapsConfig, out, progress: Callable | None = None, split_source: str = "--split-file") -> dict:
    """Import (or resume) `cfg.source` into `out`; `split_source` names cfg.val_scenes' file in
    messages. The result lists the episodes that carry no map scale and the categories the
    palette lacks (drawn as obstacle)."""
    from plmd_cli.data.collect import _no_progress

    if not 8 <= cfg.resolution <= 2048:
        raise PlmdError(f"--resolution must lie in [8, 2048] (got {cfg.resolution}).")
    if cfg.augment < 1:
        raise PlmdError(f"--augment must be at least 1 (got {cfg.augment}).")
    if cfg.metres_per_pixel is not None and not 0.001 <= cfg.metres_per_pixel <= 1.0:
        raise PlmdError(f"--metres-per-pixel must lie in [0.001, 1] (got {cfg.metres_per_pixel}); SemExp maps use 0.05.")
    palette = load_palette(cfg.palette)
    episodes = find_episodes(Path(cfg.source))
    scenes = sorted({e.scene for e in episodes})
    if cfg.val_scenes is not None:
        split = split_by_names(scenes, {s: s for s in scenes}, cfg.val_scenes, split_source)
    else:
        split = split_by_scene(scenes, cfg.seed, cfg.val_fraction)
    writer = DatasetWriter(out, cfg.to_dict(), palette)
    complete = writer.open()
    units = [f"m{e.index:04d}" for e in episodes]
    todo = [e for e, u in zip(episodes, units) if not writer.unit_done(u)]
    unscaled, unmapped = [], {}
    with (progress(len(units)) if progress else contextlib.nullcontext(_no_progress)) as advance:
        if len(units) > len(todo):
            advance(len(units) - len(todo), status="resumed")
        if not complete:
            for ep in todo:
                res = import_episode(cfg, str(out), ep, split[ep.scene])
                if res["metres_per_pixel"] is None:
                    unscaled.append(str(ep.folder.relative_to(Path(cfg.source))))
                for name, cells in res["unmapped"].items():
                    unmapped[name] = unmapped.get(name, 0) + cells
                advance(1, status=f"{res['unit']}: {res['pairs']} pairs")
    meta = writer.finalize(units, split, cfg.resolution)
    return {"out": str(out), "counts": meta["counts"], "resumed_units": len(units) - len(todo),
            "ran_units": len(todo) if not complete else 0, "unscaled_episodes": unscaled,
            "unmapped_categories": unmapped}
