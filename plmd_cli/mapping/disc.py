"""Discs on cell grids: the Euclidean disk footprint and stamping it into a grid.

One definition of "the cells within r of a cell" (centre distance <= r, in cells) for every map
layer that marks a neighbourhood: the agent's footprint in the map tensor, goals the explorer
has chosen or retired, the planner's obstacle dilation.
"""

from __future__ import annotations

import cv2
import numpy as np


def dilate(mask: np.ndarray, footprint: np.ndarray) -> np.ndarray:
    """Binary dilation of a bool mask by a symmetric odd-sized footprint, nothing outside the grid.

    The same cells as scipy.ndimage.binary_dilation(mask, structure=footprint), 15-35x faster
    (OpenCV's SIMD morphology; on a 420 x 380 window with a 9 x 9 disc, one thread: 0.15 ms against
    5.6 ms alone, 0.3 against 5 beside two other jobs): the planner dilates its window every step.
    """
    return cv2.dilate(mask.astype(np.uint8), footprint.astype(np.uint8), borderType=cv2.BORDER_CONSTANT,
                      borderValue=0).astype(bool)


def disk(radius: int) -> np.ndarray:
    """(2r+1, 2r+1) bool: cells whose centre lies within `radius` cells of the middle one."""
    r = int(radius)
    yy, xx = np.ogrid[-r : r + 1, -r : r + 1]
    return (yy * yy + xx * xx) <= r * r


def stamp_disc(grid: np.ndarray, rc: tuple[int, int], radius_cells: int, value=True, *, add: bool = False) -> None:
    """Write `value` into the cells of `grid` (2-D, in place) within `radius_cells` of `rc`.

    The disc is clipped at the grid's border; `rc` may lie outside it. add=True adds `value` to
    the disc's cells instead of overwriting them (a count of visits, for example).
    """
    r, c = rc
    rad = int(radius_cells)
    h, w = grid.shape
    r0, r1, c0, c1 = max(0, r - rad), min(h, r + rad + 1), max(0, c - rad), min(w, c + rad + 1)
    if r0 >= r1 or c0 >= c1:
        return
    disc = disk(rad)[r0 - r + rad : r1 - r + rad, c0 - c + rad : c1 - c + rad]
    if add:
        grid[r0:r1, c0:c1] += value * disc
    else:
        grid[r0:r1, c0:c1][disc] = value
