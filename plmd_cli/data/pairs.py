"""Turning one snapshot of an episode into training pairs, and the scene split: shared by
`collect` and `--from-maps`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.crop import View, crop_side_cells, make_views
from plmd_cli.data.store import PairImages
from plmd_cli.labelmap import UNKNOWN, observed_mask


def snapshot_pairs(writer, unit: str, step: int, snapshot: np.ndarray, target: np.ndarray,
                   truth: np.ndarray | None, cfg, seed_key: list[int], base: dict,
                   source_metres_per_pixel: float | None = None) -> list[dict]:
    """Write the pairs (input = mask_t * target, target, truth) of one snapshot; return their records.

    View 0 is unrotated; views 1..cfg.augment-1 get a random rotation + flip drawn from
    `seed_key + [a]`, so the bytes do not depend on the order units run in. Pairs whose input
    has fewer than cfg.min_pixels observed pixels are dropped. `source_metres_per_pixel` (the
    snapshot's cell size) lets each record carry its own metres_per_pixel: crops differ in size
    before they are resized.
    """
    valid = observed_mask(target)
    inp_full = np.where(observed_mask(snapshot), target, UNKNOWN).astype(np.int16)
    records = []
    for a in range(cfg.augment):
        view = pair_view(seed_key, a)
        views = make_views([inp_full, target, truth], valid, view, cfg.resolution, cfg.crop_margin)
        if views is None:
            continue
        inp, tgt, tru = views
        n_in = int((inp != UNKNOWN).sum())
        if n_in < cfg.min_pixels:
            continue
        pid = f"{unit}_t{step:04d}_a{a}"
        rec = {"id": pid, **base, "step": step, "aug": a, "angle_deg": round(view.angle_deg, 4), "flip": view.flip,
               "observed_fraction": round(n_in / max(1, int((tgt != UNKNOWN).sum())), 4)}
        if source_metres_per_pixel is not None:
            rec["metres_per_pixel"] = round(crop_side_cells(valid, view, cfg.crop_margin) * source_metres_per_pixel / cfg.resolution, 6)
        rec.update(writer.write_pair(pid, PairImages(inp, tgt, tru)))
        records.append(rec)
    return records


def pair_view(seed_key: list[int], aug: int) -> View:
    """View `aug` of a snapshot: 0 unrotated, the others a rotation + flip drawn from seed_key + [aug]."""
    return View() if aug == 0 else View.random(np.random.default_rng([*seed_key, aug]))


def crop_like_pair(ds, record: dict, maps: list[np.ndarray], final: np.ndarray | None = None) -> list[np.ndarray]:
    """Full-grid maps of a collected pair's scene (e.g. its true map with other furniture, or its
    rooms), rotated and cropped exactly as the pair's own maps were. `final`: the episode's final
    map (episodes/<unit>/final.png, read when not given), which the crop is placed around. The view
    is redrawn from its seed (the manifest rounds the angle), so only plmd collect's folders qualify."""
    from plmd_cli.labelmap import read_label_map

    cfg = ds.meta.get("config") or {}
    unit = record["id"].split("_t")[0]  # h0004_e00_t0125_a1 -> h0004_e00
    if final is None:
        final = read_label_map(ds.root / "episodes" / unit / "final.png", ds.palette)
    key = [int(cfg.get("seed", 0)), int(unit[1:].split("_")[0]), int(record["episode"]), int(record["step"])]
    views = make_views(maps, observed_mask(final), pair_view(key, int(record["aug"])), ds.resolution,
                       int(cfg.get("crop_margin", 2)))
    if views is None:
        raise PlmdError(f"{ds.root}: episode {unit} has an empty final map; its pairs cannot be re-cropped.")
    return views


def split_by_scene(scenes: list, seed: int, val_fraction: float) -> dict:
    """8:2 (val_fraction) by scene with a seeded shuffle; at least one val and one train scene
    when there are two or more. Keys are whatever identifies a scene (index or name)."""
    n = len(scenes)
    n_val = int(round(n * val_fraction))
    if n >= 2 and val_fraction > 0:
        n_val = min(max(1, n_val), n - 1)
    order = np.random.default_rng([seed, 0x5EED]).permutation(n)
    val = {scenes[int(i)] for i in order[:n_val]}
    return {s: ("val" if s in val else "train") for s in scenes}


def read_split_file(path) -> tuple[str, ...]:
    """The held-out (val) scene names of a split file: one name per line; blank lines and text
    after `#` are ignored. Sorted, so the recorded config does not depend on the file's order."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlmdError(f"--split-file {path} does not exist; write the held-out scene names in it, one per line.") from None
    except (OSError, UnicodeDecodeError) as e:
        raise PlmdError(f"--split-file {path} cannot be read ({e}); give a text file of scene names.") from None
    names = [line.split("#", 1)[0].strip() for line in text.splitlines()]
    names = sorted({n for n in names if n})
    if not names:
        raise PlmdError(f"--split-file {path} names no scenes; write the held-out scene names in it, one per line.")
    return tuple(names)


def split_by_names(scenes: list, names: dict, val_scenes, where: str = "--split-file") -> dict:
    """{scene key: split} with exactly the scenes named in `val_scenes` held out; `names` maps
    each key to the scene's name. Names that match no scene are an error (a typo would otherwise
    silently move a scene into training)."""
    known = {names[s] for s in scenes}
    missing = sorted(set(val_scenes) - known)
    if missing:
        shown = ", ".join(sorted(known)[:8]) + (", ..." if len(known) > 8 else "")
        raise PlmdError(f"{where} names scene(s) {', '.join(missing[:5])} that this collection does not have "
                        f"(its scenes: {shown}); fix the names.")
    val = set(val_scenes)
    return {s: ("val" if names[s] in val else "train") for s in scenes}
