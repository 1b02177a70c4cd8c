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
