"""Cheap exploration snapshots from a scene's true map: walk shortest paths, ray-cast 2-D views.

`plmd collect --explorer paths2d` (PONI's way of making training pairs, Ramakrishnan et al. 2022):
instead of rendering every view and mapping it (FBE, ~14 s per house on one core), the agent walks
geodesic shortest paths between random navigable points of the true map and "sees" the cells a
2-D ray cast reaches inside the camera's field of view and depth range. Walls and obstacles stop a
ray (after it marks them); object categories do not, because the camera at 0.88 m looks over a bed
or a sofa. What differs from FBE, on purpose or not: no segmentation or depth noise (labels are
the true ones), no 3-D occlusion by tall furniture, and paths go to random points instead of the
nearest frontier. It works on every scene with a true map, including top-down maps loaded with
--scene-dir, where FBE cannot render anything.

One step is one action of the FBE agent: a turn of `turn_deg` towards the path, or a move of
`step_m` along it; a view is cast after every step, so step counts compare with FBE snapshots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plmd_cli.labelmap import OBSTACLE, UNKNOWN
from plmd_cli.world.types import SensorSpec


@dataclass(frozen=True)
class Paths2dConfig:
    hfov_deg: float = SensorSpec.hfov_deg
    min_range_m: float = SensorSpec.min_depth_m  # the floor this near lies below the camera's view
    max_range_m: float = SensorSpec.max_depth_m
    step_m: float = 0.25  # forward move per step (the FBE agent's)
    turn_deg: float = 30.0  # turn per step
    min_goal_m: float = 2.0  # path goals at least this far (geodesic) from the agent


def visible_cells(blocks: np.ndarray, rc: tuple[float, float], heading: float, cfg: Paths2dConfig,
                  metres_per_pixel: float) -> np.ndarray:
    """(H, W) bool: the cells a 2-D ray cast from cell `rc` (row, col) reaches within the field of
    view around `heading` (radians; 0 = +col, pi/2 = +row) between the near and far range. A ray
    stops after the first `blocks` cell it meets."""
    h, w = blocks.shape
    far = cfg.max_range_m / metres_per_pixel
    # Enough rays that neighbouring rays are under half a cell apart at the far range.
    n_rays = max(8, int(math.ceil(math.radians(cfg.hfov_deg) * far * 2)))
    angles = heading + np.radians(np.linspace(-cfg.hfov_deg / 2, cfg.hfov_deg / 2, n_rays))
    dist = np.arange(0.0, far + 1e-9, 0.5)  # half-cell steps along each ray
    rr = np.floor(rc[0] + 0.5 + np.sin(angles)[:, None] * dist[None]).astype(np.int64)
    cc = np.floor(rc[1] + 0.5 + np.cos(angles)[:, None] * dist[None]).astype(np.int64)
    inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    hit = np.zeros(rr.shape, dtype=bool)
    hit[inside] = blocks[rr[inside], cc[inside]]
    # A cell is reached when no blocking cell lies before it on its ray (the blocker itself counts).
    reached = inside & (np.cumsum(hit, axis=1) - hit == 0)
    seen = reached & (dist[None] * metres_per_pixel >= cfg.min_range_m)
    out = np.zeros((h, w), dtype=bool)
    out[rr[seen], cc[seen]] = True
    return out


def _angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2 * math.pi) - math.pi


def path_views_episode(scene, truth: np.ndarray, rng: np.random.Generator, steps: int,
                       snapshot_steps: set[int], cfg: Paths2dConfig = Paths2dConfig()):
    """Walk `steps` steps of random shortest paths in `scene` and ray-cast a view after each.

    Returns ({step: (H, W) bool seen so far} for the snapshot steps, the final seen mask). `truth`
    is the scene's true label map: obstacles block rays, unknown cells (outside) are never seen."""
    mpp = scene.grid.metres_per_pixel
    blocks = truth == OBSTACLE
    known = truth != UNKNOWN
    nav = scene.navigable
    nav_cells = np.argwhere(nav)
    start = scene.sample_start(rng)
    rc = np.array(scene.grid.world_to_cell(start.x, start.y), dtype=np.float64)
    heading = float(start.heading)
    step_cells = cfg.step_m / mpp
    turn = math.radians(cfg.turn_deg)
    seen = np.zeros(truth.shape, dtype=bool)
    field = None
    snaps: dict[int, np.ndarray] = {}
    for t in range(1, steps + 1):
        if field is None or field[int(rc[0]), int(rc[1])] < 2 * mpp:  # no goal yet, or reached
            field = _next_goal_field(scene, nav_cells, rc, seen, rng, cfg)
        target = _downhill(field, nav, rc, step_cells)
        if target is not None:
            want = math.atan2(target[0] - rc[0], target[1] - rc[1])
            delta = _angle_diff(want, heading)
            if abs(delta) > turn / 2:  # turn first, as the FBE agent does
                heading += math.copysign(turn, delta)
            else:
                heading = want
                rc = np.asarray(target, dtype=np.float64)
        else:  # stuck (a goal we cannot reach): look around and pick another
            heading += turn
            field = None
        seen |= visible_cells(blocks, (rc[0], rc[1]), heading, cfg, mpp) & known
        if t in snapshot_steps:
            snaps[t] = seen.copy()
    return snaps, seen


def _next_goal_field(scene, nav_cells: np.ndarray, rc, seen: np.ndarray, rng, cfg: Paths2dConfig) -> np.ndarray:
    """The geodesic field (metres) to a random navigable cell at least cfg.min_goal_m away, one
    not seen yet while there are any (so the walk explores, as FBE's frontier goals do)."""
    here = scene.grid.cell_to_world(int(rc[0]), int(rc[1]))
    from_here = scene.geodesic_field([here])
    reachable = nav_cells[np.isfinite(from_here[nav_cells[:, 0], nav_cells[:, 1]])]
    d = from_here[reachable[:, 0], reachable[:, 1]]
    far = reachable[d >= cfg.min_goal_m]
    unseen = far[~seen[far[:, 0], far[:, 1]]]
    pool = unseen if len(unseen) else far if len(far) else reachable
    goal = pool[int(rng.integers(len(pool)))]
    return scene.geodesic_field([scene.grid.cell_to_world(int(goal[0]), int(goal[1]))])


def _downhill(field: np.ndarray, nav: np.ndarray, rc, radius: float):
    """The cell within `radius` cells of `rc`, joined to it by a straight navigable segment, with
    the lowest field value below rc's own; None when none is lower (reached or unreachable)."""
    r0, c0 = int(rc[0]), int(rc[1])
    k = int(math.ceil(radius))
    h, w = field.shape
    rows = np.arange(max(0, r0 - k), min(h, r0 + k + 1))
    cols = np.arange(max(0, c0 - k), min(w, c0 + k + 1))
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    near = (rr - r0) ** 2 + (cc - c0) ** 2 <= radius * radius
    for f in np.linspace(0.2, 0.8, 4):  # the segment must not cut a corner of a wall
        mr = np.floor(r0 + 0.5 + f * (rr - r0)).astype(np.int64)
        mc = np.floor(c0 + 0.5 + f * (cc - c0)).astype(np.int64)
        near &= nav[mr, mc]
    vals = np.where(near, field[rr, cc], np.inf)
    best = np.unravel_index(int(np.argmin(vals)), vals.shape)
    if not np.isfinite(vals[best]) or vals[best] >= field[r0, c0]:
        return None
    return int(rr[best]), int(cc[best])
