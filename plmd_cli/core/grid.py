"""GridSpec owns every conversion between world metres and map cells.

Convention used across plmd: world x/y are horizontal metres, z is up. A map cell (row, col)
covers x in [ox + col*res, ox + (col+1)*res) and y in [oy + row*res, oy + (row+1)*res), so row
grows with y and col grows with x. Images are drawn with row 0 at the top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    height: int = 480
    width: int = 480
    metres_per_pixel: float = 0.05
    origin_x: float = 0.0
    origin_y: float = 0.0

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    def world_to_cell(self, x, y):
        """World metres -> integer (row, col); works on scalars and arrays. May be out of bounds."""
        col = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.metres_per_pixel)
        row = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.metres_per_pixel)
        if np.ndim(row) == 0:
            return int(row), int(col)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(self, row, col):
        """Cell centre in world metres."""
        x = self.origin_x + (np.asarray(col, dtype=np.float64) + 0.5) * self.metres_per_pixel
        y = self.origin_y + (np.asarray(row, dtype=np.float64) + 0.5) * self.metres_per_pixel
        if np.ndim(x) == 0:
            return float(x), float(y)
        return x, y

    def in_bounds(self, row, col):
        row = np.asarray(row)
        col = np.asarray(col)
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)

    def to_dict(self) -> dict:
        return {
            "height": self.height,
            "width": self.width,
            "metres_per_pixel": self.metres_per_pixel,
            "origin_x": self.origin_x,
            "origin_y": self.origin_y,
        }
