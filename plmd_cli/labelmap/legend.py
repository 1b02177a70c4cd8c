"""A palette legend as a PNG: one swatch and name per colour."""

from __future__ import annotations

import numpy as np

from plmd_cli.labelmap.palette import Palette


def legend_image(palette: Palette, swatch: int = 22, width: int = 260) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    entries = [(f"{k} (reserved)", c) for k, c in palette.reserved.items()]
    entries += list(zip(palette.categories, palette.category_colors))
    pad = 6
    title_h = 26
    height = title_h + len(entries) * (swatch + pad) + pad
    im = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(im)
    try:
        font = ImageFont.load_default(size=14)
    except TypeError:  # Pillow without FreeType: bitmap default font
        font = ImageFont.load_default()
    draw.text((pad, 6), f"palette '{palette.name}'  (min distance {palette.min_color_distance:.0f})", fill=(0, 0, 0), font=font)
    for i, (name, color) in enumerate(entries):
        y = title_h + i * (swatch + pad)
        draw.rectangle([pad, y, pad + swatch, y + swatch], fill=tuple(color), outline=(0, 0, 0))
        draw.text((pad * 2 + swatch, y + 3), f"{name}  {tuple(color)}", fill=(0, 0, 0), font=font)
    return np.asarray(im)
