"""Label grid <-> map tensor <-> visual label maps (RGB), numpy only.

The label grid (int16, H x W) is the lossless hub every conversion goes through:
UNKNOWN=0, FREE=1, OBSTACLE=2, CATEGORY_BASE+k = category k of the palette.

Map tensor (n+4, H, W), the paper's channel order: n semantic class maps, occupancy (obstacle),
free/explored, current agent position, past positions; values in [0, 1]. An object cell is a
semantic cell that is also occupied and explored (objects are obstacles to the robot), which is
what a SemExp-style mapper produces and what makes tensor -> grid -> tensor exact.
"""

from __future__ import annotations

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap.palette import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, Palette

WHITE = np.array([255, 255, 255], dtype=np.uint8)


class UnmatchedColorsError(PlmdError):
    """Some pixels are no palette colour within the tolerance."""

    def __init__(self, count: int, total: int, examples: list[tuple[int, int, tuple[int, int, int]]], palette: str):
        self.count, self.total, self.examples = count, total, examples
        where = ", ".join(f"(row {r}, col {c}) = {rgb}" for r, c, rgb in examples)
        super().__init__(
            f"{count} of {total} pixels match no colour of palette '{palette}', e.g. {where}; "
            "pass the right --palette, or --snap to map them to the nearest colour anyway."
        )


# ---- label grid <-> tensor ---------------------------------------------------------------------


def labels_to_tensor(labels: np.ndarray, n: int) -> np.ndarray:
    """Label grid -> (n+4, H, W) float32 map tensor; position channels are zero."""
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise PlmdError(f"a label grid must be 2-D (H, W), got shape {labels.shape}.")
    if labels.size and (labels.min() < 0 or labels.max() >= CATEGORY_BASE + n):
        raise PlmdError(f"label values must lie in 0..{CATEGORY_BASE + n - 1} for {n} categories.")
    h, w = labels.shape
    tensor = np.zeros((n + 4, h, w), dtype=np.float32)
    cat = labels >= CATEGORY_BASE
    rows, cols = np.nonzero(cat)
    tensor[labels[cat].astype(np.int64) - CATEGORY_BASE, rows, cols] = 1.0
    tensor[n] = (labels == OBSTACLE) | cat
    tensor[n + 1] = labels != UNKNOWN
    return tensor


def tensor_to_labels(tensor: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """(n+4, H, W) map tensor -> label grid.

    Priority: the strongest semantic channel above `threshold`, else obstacle, else free
    (explored), else unknown. Position channels are not part of the label map.
    """
    tensor = np.asarray(tensor)
    if tensor.ndim != 3 or tensor.shape[0] < 5:
        raise PlmdError(f"a map tensor must have shape (n+4, H, W) with n >= 1, got {tensor.shape}.")
    n = tensor.shape[0] - 4
    labels = np.full(tensor.shape[1:], UNKNOWN, dtype=np.int16)
    labels[tensor[n + 1] > threshold] = FREE
    labels[tensor[n] > threshold] = OBSTACLE
    sem = tensor[:n]
    best = sem.argmax(axis=0)
    has_cat = sem.max(axis=0) > threshold
    labels[has_cat] = (best[has_cat] + CATEGORY_BASE).astype(np.int16)
    return labels


def observed_mask(labels: np.ndarray) -> np.ndarray:
    """True where the map holds an observation (anything but unknown)."""
    return np.asarray(labels) != UNKNOWN


# ---- label grid <-> visual maps ----------------------------------------------------------------


def _check_labels(labels: np.ndarray, palette: Palette) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise PlmdError(f"a label grid must be 2-D (H, W), got shape {labels.shape}.")
    if labels.size and (labels.min() < 0 or labels.max() >= CATEGORY_BASE + palette.n):
        raise PlmdError(
            f"label value {int(labels.max())} is out of range for palette '{palette.name}' "
            f"({palette.n} categories)."
        )
    return labels


def labels_to_rgb(labels: np.ndarray, palette: Palette) -> np.ndarray:
    """Combined visual label map: obstacles, free space and categories in palette colours."""
    labels = _check_labels(labels, palette)
    return palette.label_colors()[labels]


def semantic_rgb(labels: np.ndarray, palette: Palette) -> np.ndarray:
    """Semantic visual map: category colours on white."""
    labels = _check_labels(labels, palette)
    lut = palette.label_colors().copy()
    lut[:CATEGORY_BASE] = WHITE
    return lut[labels]


def obstacle_rgb(labels: np.ndarray, palette: Palette) -> np.ndarray:
    """Obstacle visual map: obstacle colour on obstacles and objects, free colour on free cells."""
    labels = _check_labels(labels, palette)
    lut = palette.label_colors().copy()
    lut[CATEGORY_BASE:] = lut[OBSTACLE]
    return lut[labels]


def rgb_to_labels(
    rgb: np.ndarray,
    palette: Palette,
    tolerance: float | None = None,
    snap: bool = False,
    repair_radius: int = 0,
) -> np.ndarray:
    """Decode an RGB visual label map by snapping each pixel to the nearest palette colour.

    Pixels farther than `tolerance` (default: just under half the palette's closest pair)
    from every colour are reported with an UnmatchedColorsError instead of silently guessed;
    `snap=True` assigns them to the nearest colour anyway.

    `repair_radius > 0` is for lossy (JPEG) input: an unmatched pixel takes the label of a
    matched neighbour within that radius whose colour is closest in luma-weighted YCbCr
    (JPEG keeps luma at full resolution and smears chroma across block edges).
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PlmdError(f"a visual label map must be an RGB image (H, W, 3), got shape {rgb.shape}.")
    colors, color_labels = palette.decode_table()
    tol = palette.default_tolerance if tolerance is None else float(tolerance)
    # Decode each distinct colour once: maps have few colours even after JPEG.
    packed = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | rgb[..., 2]
    uniq, inverse = np.unique(packed.ravel(), return_inverse=True)
    uniq_rgb = np.stack([(uniq >> 16) & 255, (uniq >> 8) & 255, uniq & 255], axis=1).astype(np.float64)
    dist = np.linalg.norm(uniq_rgb[:, None, :] - colors[None].astype(np.float64), axis=-1)
    nearest = dist.argmin(axis=1)
    ok = dist[np.arange(len(uniq)), nearest] <= tol
    labels = color_labels[nearest][inverse].reshape(packed.shape).astype(np.int16)
    if ok.all() or snap:
        return labels
    bad = ~ok[inverse].reshape(packed.shape)
    if repair_radius > 0:
        bad = _repair_from_neighbours(rgb, labels, bad, palette, repair_radius)
    if bad.any():
        bad_pixels = bad.ravel()
        idx = np.flatnonzero(bad_pixels)
        h, w = packed.shape
        examples = [(int(i // w), int(i % w), tuple(int(v) for v in rgb.reshape(-1, 3)[i])) for i in idx[:3]]
        raise UnmatchedColorsError(int(bad_pixels.sum()), int(packed.size), examples, palette.name)
    return labels


def _luma_weighted_ycbcr(rgb: np.ndarray) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    cb = -0.1687 * r - 0.3313 * g + 0.5 * b
    cr = 0.5 * r - 0.4187 * g - 0.0813 * b
    return np.stack([2.0 * y, cb, cr], axis=-1)


def _repair_from_neighbours(
    rgb: np.ndarray, labels: np.ndarray, bad: np.ndarray, palette: Palette, radius: int
) -> np.ndarray:
    """Fill unmatched pixels in place from matched neighbours; returns what is still unmatched."""
    lut = _luma_weighted_ycbcr(palette.label_colors())
    trusted = np.where(bad, -1, labels)
    padded = np.pad(trusted, radius, constant_values=-1)
    rows, cols = np.nonzero(bad)
    pixel = _luma_weighted_ycbcr(rgb[rows, cols])
    best = np.full(len(rows), np.inf)
    best_label = np.full(len(rows), -1, dtype=np.int16)
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            cand = padded[rows + radius + dr, cols + radius + dc]
            dist = np.linalg.norm(pixel - lut[np.maximum(cand, 0)], axis=-1)
            dist[cand < 0] = np.inf
            better = dist < best
            best[better] = dist[better]
            best_label[better] = cand[better]
    fixed = best_label >= 0
    labels[rows[fixed], cols[fixed]] = best_label[fixed]
    still = np.zeros_like(bad)
    still[rows[~fixed], cols[~fixed]] = True
    return still


def labels_from_parts(sem_rgb: np.ndarray, obs_rgb: np.ndarray, palette: Palette, snap: bool = False) -> np.ndarray:
    """Combine a semantic and an obstacle visual map back into one label grid."""
    obstacle = rgb_to_labels(obs_rgb, palette, snap=snap)
    semantic = rgb_to_labels(sem_rgb, palette, snap=snap)
    obstacle[obstacle >= CATEGORY_BASE] = OBSTACLE
    return np.where(semantic >= CATEGORY_BASE, semantic, obstacle).astype(np.int16)


def remap_labels(labels: np.ndarray, source: Palette, target: Palette) -> tuple[np.ndarray, dict[str, int]]:
    """Re-express a label grid in another palette's categories, by name and alias.

    Categories the target lacks become obstacles; returns the grid and {category: cells} of those.
    """
    labels = _check_labels(labels, source)
    lut = np.arange(CATEGORY_BASE + source.n, dtype=np.int16)
    unmapped = []
    for k, name in enumerate(source.categories):
        j = target.find_category(name)
        lut[CATEGORY_BASE + k] = OBSTACLE if j is None else CATEGORY_BASE + j
        if j is None:
            unmapped.append(k)
    out = lut[labels]
    dropped = {}
    for k in unmapped:
        count = int((labels == CATEGORY_BASE + k).sum())
        if count:
            dropped[source.categories[k]] = count
    return out, dropped


def resize_nearest(labels: np.ndarray, height: int, width: int | None = None) -> np.ndarray:
    """Nearest-neighbour resize of a label grid, sampling cell centres: exact for integer labels
    (no blending invents a label) and deterministic. `width` defaults to `height` (a square)."""
    width = height if width is None else width
    h, w = labels.shape[:2]
    if (h, w) == (height, width):
        return labels
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.int64), w - 1)
    return np.ascontiguousarray(labels[rows[:, None], cols[None, :]])
