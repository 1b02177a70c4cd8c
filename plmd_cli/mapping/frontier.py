"""Frontiers: explored free cells that touch unknown space (the explorer clusters them itself)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def fill_small_holes(explored: np.ndarray, max_hole_cells: int) -> np.ndarray:
    """Treat enclosed unknown pockets of at most `max_hole_cells` as explored.

    Sparse depth leaves pinholes inside seen rooms; as frontiers they would pull the agent around
    for nothing, since it sees them the moment it gets near.
    """
    if max_hole_cells <= 0:
        return explored
    lab, n = ndimage.label(~explored)
    if n == 0:
        return explored
    sizes = np.bincount(lab.ravel())
    small = sizes <= max_hole_cells
    small[0] = False
    return explored | small[lab]


def frontier_mask(explored: np.ndarray, obstacle: np.ndarray, max_hole_cells: int = 0) -> np.ndarray:
    """Explored, obstacle-free cells with an unknown 4-neighbour (pinholes ignored, see above)."""
    explored = fill_small_holes(explored, max_hole_cells)
    free = explored & ~obstacle
    unknown = ~explored
    near_unknown = ndimage.binary_dilation(unknown, structure=ndimage.generate_binary_structure(2, 1))
    return free & near_unknown


def frontier_pieces(front: np.ndarray, min_cells: int) -> list[np.ndarray]:
    """8-connected pieces of a frontier mask with at least `min_cells` cells, as (K, 2) arrays."""
    lab, n = ndimage.label(front, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return []
    order = np.argsort(lab.ravel(), kind="stable")
    flat = lab.ravel()[order]
    starts = np.searchsorted(flat, np.arange(1, n + 1))
    ends = np.searchsorted(flat, np.arange(1, n + 1), side="right")
    w = front.shape[1]
    pieces = []
    for s, e in zip(starts, ends):
        if e - s >= min_cells:
            idx = order[s:e]
            pieces.append(np.stack([idx // w, idx % w], axis=1))
    return pieces
