"""Map-quality metrics on label grids (numpy only).

Every metric takes a prediction and a reference of the same shape plus an optional boolean
`region` (e.g. the cells that were unknown in the input); only cells in the region count.

Conventions (the paper states none beyond PSNR's formula, A.4):
- PSNR = 20 log10(MAX / sqrt(MSE)) on RGB visual label maps, MAX = 255, MSE over the region's
  pixels and all three channels. Identical images give +inf (MSE = 0); an empty region gives nan.
  Averages over pairs clamp inf to PSNR_CAP_DB (see `finite_psnr`) so one perfect pair cannot
  turn a mean into inf.
- Obstacle IoU: a cell is an obstacle when it is OBSTACLE or an object (category) cell, as in the
  obstacle visual map c; IoU = |P & T| / |P | T| over the region. Both empty -> nan.
- Semantic mIoU: mean IoU over the categories present (in the region) in the reference or in the
  prediction. None present -> nan.
- Boundary F1: a boundary cell is one whose label differs from one of its 4 neighbours. A
  predicted boundary cell in the region is correct when a reference boundary cell lies within
  `tolerance` cells (Euclidean), and vice versa for recall; F1 = 2PR / (P + R). Default
  tolerance 2 cells (10 cm at 5 cm cells). No boundary in either -> nan; in only one -> 0.
- Goal hit: the chosen goal cell lies within `radius_m` (1 m) of any reference cell of the goal
  category, using the map's metres per pixel; None when the reference has no
  cell of the category (nothing to find). Chance: the share of the house's cells (cells the
  reference knows) that would be a hit, i.e. the expected hit of a uniformly random guess.
- Accuracy: the share of region cells whose label is exactly right (free, obstacle or category).
nan results mean "not applicable" and are skipped by `nanmean`-style aggregates.
"""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.labelmap import CATEGORY_BASE, OBSTACLE

PSNR_CAP_DB = 100.0
BOUNDARY_TOLERANCE = 2


def _region(shape, region) -> np.ndarray:
    if region is None:
        return np.ones(shape[:2], dtype=bool)
    region = np.asarray(region, dtype=bool)
    if region.shape != tuple(shape[:2]):
        raise ValueError(f"region shape {region.shape} does not match the map shape {shape[:2]}")
    return region


def _same_shape(a: np.ndarray, b: np.ndarray) -> None:
    if a.shape != b.shape:
        raise ValueError(f"prediction shape {a.shape} does not match reference shape {b.shape}")


def psnr(pred: np.ndarray, ref: np.ndarray, region: np.ndarray | None = None, max_value: float = 255.0) -> float:
    """PSNR in dB of two images (H, W) or (H, W, C) over `region`; inf if identical, nan if empty."""
    pred, ref = np.asarray(pred), np.asarray(ref)
    _same_shape(pred, ref)
    mask = _region(pred.shape, region)
    if not mask.any():
        return float("nan")
    diff = pred[mask].astype(np.float64) - ref[mask].astype(np.float64)
    mse = float(np.mean(diff**2))
    if mse == 0.0:
        return float("inf")
    return 20.0 * math.log10(max_value / math.sqrt(mse))


def finite_psnr(value: float, cap: float = PSNR_CAP_DB) -> float:
    """Clamp +inf (identical images) to `cap` for averaging; nan stays nan."""
    return cap if value == float("inf") else min(value, cap)


def iou(pred_mask: np.ndarray, ref_mask: np.ndarray, region: np.ndarray | None = None) -> float:
    pred_mask, ref_mask = np.asarray(pred_mask, bool), np.asarray(ref_mask, bool)
    _same_shape(pred_mask, ref_mask)
    mask = _region(pred_mask.shape, region)
    p, t = pred_mask & mask, ref_mask & mask
    union = int((p | t).sum())
    return float("nan") if union == 0 else int((p & t).sum()) / union


def obstacle_cells(labels: np.ndarray) -> np.ndarray:
    labels = np.asarray(labels)
    return (labels == OBSTACLE) | (labels >= CATEGORY_BASE)


def obstacle_iou(pred: np.ndarray, ref: np.ndarray, region: np.ndarray | None = None) -> float:
    return iou(obstacle_cells(pred), obstacle_cells(ref), region)


def semantic_miou(pred: np.ndarray, ref: np.ndarray, region: np.ndarray | None = None) -> float:
    pred, ref = np.asarray(pred), np.asarray(ref)
    _same_shape(pred, ref)
    mask = _region(pred.shape, region)
    p, t = pred[mask], ref[mask]
    present = np.union1d(p[p >= CATEGORY_BASE], t[t >= CATEGORY_BASE])
    if present.size == 0:
        return float("nan")
    scores = [np.sum((p == c) & (t == c)) / np.sum((p == c) | (t == c)) for c in present]
    return float(np.mean(scores))


def boundary_cells(labels: np.ndarray) -> np.ndarray:
    """Cells whose label differs from at least one 4-neighbour (map edges are not boundaries)."""
    labels = np.asarray(labels)
    b = np.zeros(labels.shape, dtype=bool)
    dv = labels[1:, :] != labels[:-1, :]
    dh = labels[:, 1:] != labels[:, :-1]
    b[1:, :] |= dv
    b[:-1, :] |= dv
    b[:, 1:] |= dh
    b[:, :-1] |= dh
    return b


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Binary dilation with a Euclidean disk of `radius` cells (numpy shifts; radius is small)."""
    mask = np.asarray(mask, dtype=bool)
    if radius <= 0:
        return mask.copy()
    h, w = mask.shape
    out = np.zeros_like(mask)
    for dr in range(-radius, radius + 1):
        for dc in range(-radius, radius + 1):
            if dr * dr + dc * dc > radius * radius:
                continue
            src = mask[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
            out[max(0, dr) : h - max(0, -dr), max(0, dc) : w - max(0, -dc)] |= src
    return out


def boundary_f1(
    pred: np.ndarray, ref: np.ndarray, region: np.ndarray | None = None, tolerance: int = BOUNDARY_TOLERANCE
) -> float:
    pred, ref = np.asarray(pred), np.asarray(ref)
    _same_shape(pred, ref)
    mask = _region(pred.shape, region)
    bp, bt = boundary_cells(pred), boundary_cells(ref)
    # Matches may lie just outside the region (a boundary on the region's edge still counts).
    p_in, t_in = bp & mask, bt & mask
    n_p, n_t = int(p_in.sum()), int(t_in.sum())
    if n_p == 0 and n_t == 0:
        return float("nan")
    if n_p == 0 or n_t == 0:
        return 0.0
    precision = int((p_in & dilate(bt, tolerance)).sum()) / n_p
    recall = int((t_in & dilate(bp, tolerance)).sum()) / n_t
    if precision + recall == 0:
        return 0.0
    return 2 * precision * recall / (precision + recall)


def goal_hit(
    goal_rc: tuple[int, int] | None,
    ref: np.ndarray,
    category_label: int,
    metres_per_pixel: float,
    radius_m: float = 1.0,
) -> bool | None:
    """True when `goal_rc` is within `radius_m` of a reference cell of the category.

    None when the reference has no such cell (not applicable); False when no goal was chosen.
    Distances run between cell centres.
    """
    rows, cols = np.nonzero(np.asarray(ref) == category_label)
    if rows.size == 0:
        return None
    if goal_rc is None:
        return False
    d = np.hypot(rows - goal_rc[0], cols - goal_rc[1]) * metres_per_pixel
    return bool(d.min() <= radius_m + 1e-9)


def cell_accuracy(pred: np.ndarray, ref: np.ndarray, region: np.ndarray | None = None) -> float:
    """Share of region cells whose label is exactly right (NaN for an empty region)."""
    m = _region(np.asarray(ref).shape, region)
    return float((np.asarray(pred)[m] == np.asarray(ref)[m]).mean()) if m.any() else float("nan")


def chance_goal_hit(ref: np.ndarray, category_label: int, metres_per_pixel: float, radius_m: float = 1.0) -> float | None:
    """Expected goal hit of a uniformly random cell of the house (a cell the reference knows):
    the share of those cells within `radius_m` of a reference cell of the category. The floor a
    goal-finding method must beat to be better than guessing. None when the category is absent."""
    from scipy import ndimage

    ref = np.asarray(ref)
    goal = ref == category_label
    if not goal.any():
        return None
    inside = ref != 0
    dist = ndimage.distance_transform_edt(~goal) * metres_per_pixel
    return float((dist[inside] <= radius_m + 1e-9).mean())


def map_metrics(
    pred: np.ndarray,
    ref: np.ndarray,
    pred_rgb: np.ndarray,
    ref_rgb: np.ndarray,
    region: np.ndarray,
    tolerance: int = BOUNDARY_TOLERANCE,
) -> dict[str, float]:
    """All map-quality metrics of one prediction: on `region` and PSNR on the full image too."""
    return {
        "psnr": psnr(pred_rgb, ref_rgb, region),
        "psnr_full": psnr(pred_rgb, ref_rgb),
        "obstacle_iou": obstacle_iou(pred, ref, region),
        "semantic_miou": semantic_miou(pred, ref, region),
        "boundary_f1": boundary_f1(pred, ref, region, tolerance),
        "accuracy": cell_accuracy(pred, ref, region),
    }


def goal_hits_by_category(rows: list[dict]) -> dict:
    """One method's per-pair evaluate rows -> {goal: {"trials", "goal_hit_rate"[, "goal_hit_rate_prob"]}}:
    which goal categories a method finds and which it misses (an overall rate hides that)."""
    out: dict = {}
    for key, name in (("goal_hits", "goal_hit_rate"), ("goal_hits_prob", "goal_hit_rate_prob")):
        per: dict[str, list] = {}
        for row in rows:
            for goal, hit in (row.get(key) or {}).items():
                per.setdefault(goal, []).append(float(hit))
        for goal, hits in sorted(per.items()):
            out.setdefault(goal, {"trials": len(hits)})[name] = float(np.mean(hits))
    return out
