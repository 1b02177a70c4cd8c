"""Image pixels -> map cells through depth, with the mapper's own camera model and pose transform."""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.mapping.mapper import camera_points


def frame_cells(obs, sensor, grid, depth: np.ndarray | None = None):
    """(rows, cols, flat pixel index) of every pixel with a depth reading, on `grid` (in bounds)."""
    pts, idx = camera_points(obs.depth if depth is None else depth, sensor, obs.pose.elevation)
    c, s = math.cos(obs.pose.heading), math.sin(obs.pose.heading)
    wx = obs.pose.x + pts[:, 0] * c - pts[:, 1] * s
    wy = obs.pose.y + pts[:, 0] * s + pts[:, 1] * c
    rows, cols = grid.world_to_cell(wx, wy)
    ok = grid.in_bounds(rows, cols)
    return rows[ok], cols[ok], idx[ok]


def pixels_to_cells(obs, pixels_rc: np.ndarray, sensor, grid) -> np.ndarray:
    """Unique map cells (K, 2) that image pixels (row, col) of an observation land on (pixels
    without a depth reading are dropped)."""
    if len(pixels_rc) == 0:
        return np.zeros((0, 2), np.int64)
    depth = np.zeros_like(obs.depth)
    rr, cc = pixels_rc[:, 0], pixels_rc[:, 1]
    depth[rr, cc] = obs.depth[rr, cc]
    rows, cols, _idx = frame_cells(obs, sensor, grid, depth)
    if len(rows) == 0:
        return np.zeros((0, 2), np.int64)
    return np.unique(np.stack([rows, cols], axis=1), axis=0)
