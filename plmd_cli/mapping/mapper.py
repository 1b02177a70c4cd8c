"""SemExp-style semantic mapper: depth + semantic frames -> geocentric map tensor (n+4, H, W).

Pipeline per step (Chaplot et al. 2020, "Object Goal Navigation using Goal-Oriented Semantic
Exploration"), vectorised with numpy:

1. depth -> point cloud in the camera frame with the pinhole focal length (W/2)/tan(hfov/2)
   (depth is planar z-depth, as habitat and the embedded simulator render it);
2. camera height + elevation (tilt) transform -> points in an egocentric, gravity-aligned frame
   (forward, left, up) with z measured from the floor;
3. height bins of `height_bin_m` (5 cm): a point counts as an obstacle when its bin lies in the
   obstacle band (25-85 cm by default); every valid point up to the band top (including the floor
   in view) marks its cell explored; semantic channels count category points from the same band;
4. the egocentric points are rotated by the heading and translated by the position into the
   geocentric grid. SemExp rotates a rasterised egocentric patch with an affine grid sample; we
   rotate the points before rasterising, which is the same transform without the resampling blur;
5. element-wise max fusion with the running map (once seen, an obstacle stays).

The map lives on a fixed `GridSpec` in world coordinates, so a map built in a scene lines up with
the scene's own top-down labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plmd_cli.core.grid import GridSpec
from plmd_cli.mapping.disc import stamp_disc
from plmd_cli.world.types import AgentSpec, Observation, Pose, SensorSpec


@dataclass(frozen=True)
class MapperConfig:
    obstacle_min_m: float = 0.25  # obstacle band (SemExp: 25 cm .. agent height)
    obstacle_max_m: float = 0.85
    height_bin_m: float = 0.05  # points are binned in 5 cm slabs before the band test
    obstacle_min_points: int = 1  # SemExp map_pred_threshold = 1 point per cell
    explored_min_points: int = 1  # SemExp exp_pred_threshold = 1
    # SemExp counts points of any height as explored; we stop at the band top, because a ceiling
    # or the upper part of a wall seen from afar says nothing about the floor beneath it, and would
    # paint wall and furniture cells as free space.
    explored_max_m: float | None = None  # default: obstacle_max_m
    category_min_points: int = 3  # SemExp cat_pred_threshold is 5 on 160x120 frames; 3 keeps cups
    agent_radius_m: float = AgentSpec().radius_m  # the agent's footprint is explored free space
    # A depth hit lies on the surface of what it hit; push it 1 cm further along the ray so that a
    # surface lying exactly on a cell border lands in the obstacle's cell, not the free one before it.
    surface_push_m: float = 0.01
    max_range_m: float | None = None  # default: sensor.max_depth_m
    # Far floor is sampled sparsely (at 4 m, consecutive image rows land ~20 cm apart on the floor),
    # which leaves stripes of unknown inside seen rooms. Two floor hits in consecutive rows of one
    # column bound a visible strip of the same floor plane, so the cells between them are explored.
    fill_floor_gaps: bool = True
    floor_max_m: float = 0.1  # a point this low counts as floor
    floor_gap_max_m: float = 1.0  # never bridge larger gaps (occlusion edges, doorways)


def camera_points(depth: np.ndarray, sensor: SensorSpec, elevation: float) -> tuple[np.ndarray, np.ndarray]:
    """Valid depth pixels -> (N, 3) points (forward, left, up-from-floor) and their flat pixel index.

    Camera frame: optical axis forward, image rows grow downwards, columns to the right.
    Elevation (radians, positive up) rotates the camera about its left axis.
    """
    h, w = depth.shape
    f = (w / 2.0) / math.tan(math.radians(sensor.hfov_deg) / 2.0)
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    flat = depth.reshape(-1)
    idx = np.flatnonzero((flat > 0) & np.isfinite(flat))
    d = flat[idx].astype(np.float64)
    v, u = np.divmod(idx, w)
    fwd_c = d
    left_c = -(u - cx) * d / f
    up_c = (cy - v) * d / f
    ce, se = math.cos(elevation), math.sin(elevation)
    fwd = fwd_c * ce - up_c * se
    up = fwd_c * se + up_c * ce
    pts = np.stack([fwd, left_c, up + sensor.camera_height_m], axis=1)
    return pts, idx


class SemanticMapper:
    """Builds the paper's MapState M_t (n semantic, obstacle, explored, current pos, past pos).

    `category_map[k]` maps scene category index k (what Observation.semantic holds) to a palette
    category index (the semantic channel); -1 drops that category.
    """

    def __init__(
        self,
        grid: GridSpec,
        n_categories: int,
        sensor: SensorSpec | None = None,
        category_map: list[int] | None = None,
        config: MapperConfig | None = None,
    ) -> None:
        self.grid = grid
        self.n = int(n_categories)
        self.sensor = sensor or SensorSpec()
        self.config = config or MapperConfig()
        if category_map is None:
            category_map = list(range(self.n))
        lut = np.asarray(category_map, dtype=np.int64)
        if lut.size and (lut.max() >= self.n or lut.min() < -1):
            raise ValueError(f"category_map entries must lie in [-1, {self.n - 1}]")
        self._lut = lut
        self.map_tensor = np.zeros((self.n + 4, grid.height, grid.width), dtype=np.float32)
        self.pose: Pose | None = None
        self.steps = 0

    # channel indices into map_tensor (not label values: plmd_cli.labelmap.OBSTACLE is one)
    @property
    def OBSTACLE_CHANNEL(self) -> int:
        return self.n

    @property
    def EXPLORED_CHANNEL(self) -> int:
        return self.n + 1

    @property
    def CURRENT_CHANNEL(self) -> int:
        return self.n + 2

    @property
    def PAST_CHANNEL(self) -> int:
        return self.n + 3

    def reset(self, pose: Pose) -> None:
        self.map_tensor[:] = 0.0
        self.steps = 0
        self._mark_agent(pose)

    def update(self, obs: Observation) -> np.ndarray:
        """Fuse one observation into the map; returns the map tensor (a view, do not keep)."""
        self.steps += 1
        pose = obs.pose
        cfg = self.config
        pts, pix = camera_points(obs.depth, self.sensor, pose.elevation)
        max_range = cfg.max_range_m if cfg.max_range_m is not None else self.sensor.max_depth_m
        keep = np.hypot(pts[:, 0], pts[:, 1]) <= max_range + 1e-6
        pts, pix = pts[keep], pix[keep]

        if cfg.surface_push_m:
            rng = np.hypot(pts[:, 0], pts[:, 1])
            push = np.where(pts[:, 2] > cfg.floor_max_m, cfg.surface_push_m / np.maximum(rng, 1e-6), 0.0)
            pts[:, 0] += pts[:, 0] * push
            pts[:, 1] += pts[:, 1] * push
        # egocentric (forward, left) -> world (x, y): rotate by heading, translate by position
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        wx = pose.x + pts[:, 0] * c - pts[:, 1] * s
        wy = pose.y + pts[:, 0] * s + pts[:, 1] * c
        rows, cols = self.grid.world_to_cell(wx, wy)
        inb = self.grid.in_bounds(rows, cols)
        rows, cols, z, pix = rows[inb], cols[inb], pts[inb, 2], pix[inb]
        cell = rows * self.grid.width + cols
        ncell = self.grid.height * self.grid.width

        # 5 cm height bins; a bin belongs to the band when its centre does
        zbin_centre = (np.floor(z / cfg.height_bin_m) + 0.5) * cfg.height_bin_m
        band = (zbin_centre >= cfg.obstacle_min_m) & (zbin_centre <= cfg.obstacle_max_m)

        top = cfg.explored_max_m if cfg.explored_max_m is not None else cfg.obstacle_max_m
        low = zbin_centre <= top
        explored = np.bincount(cell[low], minlength=ncell) >= cfg.explored_min_points
        if cfg.fill_floor_gaps:
            explored.reshape(-1)[self._floor_gap_cells(obs.depth.shape, pix, wx[inb], wy[inb], z)] = True
        obstacle = np.bincount(cell[band], minlength=ncell) >= cfg.obstacle_min_points
        m = self.map_tensor
        hw = self.grid.shape
        np.maximum(m[self.EXPLORED_CHANNEL], explored.reshape(hw), out=m[self.EXPLORED_CHANNEL])
        np.maximum(m[self.OBSTACLE_CHANNEL], obstacle.reshape(hw), out=m[self.OBSTACLE_CHANNEL])

        if self.n and self._lut.size:
            sem = obs.semantic.reshape(-1)[pix[band]].astype(np.int64)
            bc = cell[band]
            ok = (sem >= 0) & (sem < self._lut.size)
            ch = self._lut[sem[ok]]
            bc = bc[ok]
            good = ch >= 0
            ch, bc = ch[good], bc[good]
            if ch.size:
                counts = np.bincount(ch * ncell + bc, minlength=self.n * ncell).reshape(self.n, *hw)
                np.maximum(m[: self.n], counts >= cfg.category_min_points, out=m[: self.n])

        self._mark_agent(pose)
        return m

    def _floor_gap_cells(self, shape, pix, wx, wy, z) -> np.ndarray:
        """Flat cell indices on the straight floor segments between vertically adjacent floor hits."""
        cfg = self.config
        h, w = shape
        floor = z <= cfg.floor_max_m
        img_x = np.full(h * w, np.nan)
        img_y = np.full(h * w, np.nan)
        img_x[pix[floor]] = wx[floor]
        img_y[pix[floor]] = wy[floor]
        img_x, img_y = img_x.reshape(h, w), img_y.reshape(h, w)
        x0, y0, x1, y1 = img_x[:-1], img_y[:-1], img_x[1:], img_y[1:]
        gap = np.hypot(x1 - x0, y1 - y0)
        ok = np.isfinite(gap) & (gap > self.grid.metres_per_pixel) & (gap <= cfg.floor_gap_max_m)
        if not ok.any():
            return np.zeros(0, dtype=np.int64)
        x0, y0, x1, y1, gap = x0[ok], y0[ok], x1[ok], y1[ok], gap[ok]
        n_max = int(np.ceil(cfg.floor_gap_max_m / (self.grid.metres_per_pixel / 2)))
        t = (np.arange(1, n_max) / n_max)[None, :]
        keep = (t * gap[:, None]) < gap[:, None]  # all samples lie strictly inside the segment
        sx = (x0[:, None] + t * (x1 - x0)[:, None])[keep]
        sy = (y0[:, None] + t * (y1 - y0)[:, None])[keep]
        rows, cols = self.grid.world_to_cell(sx, sy)
        inb = self.grid.in_bounds(rows, cols)
        return rows[inb] * self.grid.width + cols[inb]

    def _mark_agent(self, pose: Pose) -> None:
        """Current position (a footprint disc), past positions, and the footprint as explored free."""
        self.pose = pose
        m = self.map_tensor
        r, c = self.grid.world_to_cell(pose.x, pose.y)
        rad = max(1, int(round(self.config.agent_radius_m / self.grid.metres_per_pixel)))
        m[self.CURRENT_CHANNEL] = 0.0
        stamp_disc(m[self.CURRENT_CHANNEL], (r, c), rad, 1.0)
        stamp_disc(m[self.EXPLORED_CHANNEL], (r, c), rad, 1.0)
        if self.grid.in_bounds(r, c):
            m[self.PAST_CHANNEL, r, c] = 1.0

    # read-outs ----------------------------------------------------------------------------
    @property
    def obstacle(self) -> np.ndarray:
        return self.map_tensor[self.OBSTACLE_CHANNEL] > 0.5

    @property
    def explored(self) -> np.ndarray:
        return self.map_tensor[self.EXPLORED_CHANNEL] > 0.5

    def labels(self) -> np.ndarray:
        """The label grid (0 unknown, 1 free, 2 obstacle, 3+k category k)."""
        from plmd_cli.labelmap import tensor_to_labels

        return tensor_to_labels(self.map_tensor)
