"""Frontiers: explored free cells that touch unknown space, grouped into connected clusters."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Frontier:
    cells: np.ndarray  # (k, 2) int rows/cols
    centroid: tuple[float, float]  # (row, col)

    @property
    def size(self) -> int:
        return int(self.cells.shape[0])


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


def find_frontiers(explored: np.ndarray, obstacle: np.ndarray, min_size: int = 5,
                   max_hole_cells: int = 0) -> list[Frontier]:
    """Frontier clusters (8-connected) with at least `min_size` cells, largest first.

    Tiny clusters are mostly depth speckle between two seen cells; SemExp-style FBE ignores them.
    """
    mask = frontier_mask(explored, obstacle, max_hole_cells)
    labels, n = ndimage.label(mask, structure=_EIGHT)
    if n == 0:
        return []
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    out: list[Frontier] = []
    rows, cols = np.nonzero(labels)
    lab = labels[rows, cols]
    order = np.argsort(lab, kind="stable")
    rows, cols, lab = rows[order], cols[order], lab[order]
    bounds = np.searchsorted(lab, np.arange(1, n + 2))
    for k in range(1, n + 1):
        if sizes[k] < min_size:
            continue
        a, b = bounds[k - 1], bounds[k]
        cells = np.stack([rows[a:b], cols[a:b]], axis=1)
        out.append(Frontier(cells=cells, centroid=(float(cells[:, 0].mean()), float(cells[:, 1].mean()))))
    out.sort(key=lambda f: (-f.size, f.centroid))
    return out
