"""A PNG strip of one collect episode: label-map snapshots at chosen steps beside the true map.

    python -m plmd_cli.data.strip --out docs/collect/episode_strip.png [--house 0] [--steps 25 100 250 500]
                                  [--explorer fbe|paths2d]
"""

from __future__ import annotations

import argparse

import numpy as np

from plmd_cli.core.io import atomic_save_png
from plmd_cli.data.collect import CollectConfig, episode_snapshots, load_ref
from plmd_cli.data.crop import View, make_views
from plmd_cli.labelmap import labels_to_rgb, load_palette, observed_mask


def episode_strip(house: int = 0, steps=(25, 100, 250, 500), seed: int = 0, semantics: str = "noisy",
                  tile: int = 256, palette_name: str = "plmd", explorer: str = "fbe") -> tuple[np.ndarray, dict]:
    from PIL import Image, ImageDraw, ImageFont

    palette = load_palette(palette_name)
    cfg = CollectConfig(seed=seed, steps=max(steps), semantics=semantics, palette=palette_name, explorer=explorer)
    scene = load_ref(f"procedural:{seed + house}")
    truth = np.asarray(scene.topdown_labels(palette), dtype=np.int16)
    snaps, _, _ = episode_snapshots(cfg, scene, truth, [seed, house, 0], set(steps))
    maps = [snaps[s] for s in steps] + [truth]
    views = make_views(maps, observed_mask(truth), View(), tile)
    captions = [f"step {s}" for s in steps] + ["true map"]
    pad, cap_h = 6, 22
    w = len(views) * (tile + pad) + pad
    im = Image.new("RGB", (w, tile + cap_h + 2 * pad), (255, 255, 255))
    draw = ImageDraw.Draw(im)
    try:
        font = ImageFont.load_default(size=15)
    except TypeError:
        font = ImageFont.load_default()
    nav = scene.navigable
    info = {}
    for i, (v, cap) in enumerate(zip(views, captions)):
        x = pad + i * (tile + pad)
        im.paste(Image.fromarray(labels_to_rgb(v, palette)), (x, pad + cap_h))
        draw.rectangle([x - 1, pad + cap_h - 1, x + tile, pad + cap_h + tile], outline=(0, 0, 0))
        if i < len(steps):
            frac = float((observed_mask(maps[i]) & nav).sum() / nav.sum())
            info[cap] = round(frac, 3)
            cap = f"{cap}: {100 * frac:.0f}% explored"
        draw.text((x, pad), cap, fill=(0, 0, 0), font=font)
    return np.asarray(im), {"house": scene.name, "explored_fraction": info}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--house", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, nargs="+", default=[25, 100, 250, 500])
    ap.add_argument("--explorer", choices=["fbe", "paths2d"], default="fbe")
    args = ap.parse_args()
    img, info = episode_strip(args.house, tuple(args.steps), args.seed, explorer=args.explorer)
    atomic_save_png(args.out, img)
    print(info)


if __name__ == "__main__":
    main()
