"""Draw a localization result on its map: faded map, clusters in distinct colours, ranked cores.

The chosen goal (rank 0) gets a large red ring and cross; other candidates a small ring with their
rank; goal pixels HDBSCAN rejected as noise are dark grey; the reference point is a blue square.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from plmd_cli.labelmap import Palette, labels_to_rgb, load_palette
from plmd_cli.localize.cluster import NOISE, LocalizationResult

# Distinct, saturated cluster colours (cycled); none is close to white or the fade.
CLUSTER_COLORS = np.array(
    [
        (230, 25, 75), (60, 180, 75), (0, 130, 200), (245, 130, 48), (145, 30, 180),
        (70, 240, 240), (240, 50, 230), (128, 128, 0), (0, 128, 128), (170, 110, 40),
    ],
    dtype=np.uint8,
)
NOISE_COLOR = np.array((90, 90, 90), dtype=np.uint8)


def overlay_image(
    labels: np.ndarray,
    palette: Palette | str,
    result: LocalizationResult,
    reference_rc: tuple[float, float] | None = None,
    min_side: int = 512,
) -> np.ndarray:
    """(H*k, W*k, 3) uint8 overlay, upscaled by an integer k so the short side is >= min_side."""
    palette = load_palette(palette)
    base = labels_to_rgb(labels, palette).astype(np.float32)
    # Fade the map towards white so the clusters stand out, but keep the layout readable.
    img = (0.35 * base + 0.65 * 255).astype(np.uint8)
    cmap = result.cluster_map
    img[cmap == NOISE] = NOISE_COLOR
    for cand in result.candidates:
        img[cmap == cand.cluster_id] = CLUSTER_COLORS[cand.cluster_id % len(CLUSTER_COLORS)]

    h, w = img.shape[:2]
    k = max(1, int(np.ceil(min_side / max(1, min(h, w)))))
    big = Image.fromarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))
    draw = ImageDraw.Draw(big)

    def centre(row: float, col: float) -> tuple[float, float]:
        return ((col + 0.5) * k, (row + 0.5) * k)

    for cand in reversed(result.candidates):  # best drawn last, on top
        x, y = centre(cand.row, cand.col)
        if cand.cluster_id == 0:
            r = max(6, 3 * k)
            draw.ellipse([x - r, y - r, x + r, y + r], outline=(220, 0, 0), width=max(2, k // 2))
            draw.line([x - r, y, x + r, y], fill=(220, 0, 0), width=max(2, k // 3))
            draw.line([x, y - r, x, y + r], fill=(220, 0, 0), width=max(2, k // 3))
        else:
            r = max(4, 2 * k)
            draw.ellipse([x - r, y - r, x + r, y + r], outline=(0, 0, 0), width=2)
        draw.text((x + r + 2, y - r), f"#{cand.cluster_id + 1} ({cand.score:.2f})", fill=(0, 0, 0))
    if reference_rc is not None:
        x, y = centre(*reference_rc)
        r = max(4, 2 * k)
        draw.rectangle([x - r, y - r, x + r, y + r], outline=(0, 60, 220), width=2)
    title = f"goal '{result.goal}': {len(result.candidates)} cluster(s), {result.goal_pixels} goal px"
    draw.rectangle([0, 0, 8 + 6 * len(title), 14], fill=(255, 255, 255))
    draw.text((4, 2), title, fill=(0, 0, 0))
    return np.asarray(big)
