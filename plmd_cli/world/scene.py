"""Scene: a triangle mesh with per-face instance labels, an instance table, and a navigable grid.

Everything downstream (simulator, mapping ground truth, episodes, navigation metrics) uses this
type. Sources (a procedural house, a mesh file, a top-down semantic map) build one in
`plmd_cli.world.sources`, all through `load_scene(path)`.

Geometry analysis is generic (works for any mesh): the triangles are sampled every 2.5 cm and the
samples rasterised on the 5 cm grid:
- floor  = up-facing surface samples within 10 cm of z = 0;
- obstacle (for moving) = any sample with 0.10 m <= z <= 1.50 m (the agent's body);
- obstacle (for the top-down map) = any sample at z >= 0.10 m on a surface that is not facing
  down (a ceiling's underside is not an obstacle), up to 3 m;
- navigable = floor cells whose distance to the nearest moving-obstacle cell is at least the agent
  radius (plus half a cell), restricted to the largest 4-connected component.
On top of that: the top-down label grid, the view points of each categorised instance, and
geodesic distances (scikit-fmm) over the navigable cells.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN
from plmd_cli.world.mesh import sample_edges, sample_triangles
from plmd_cli.world.types import AgentSpec, Pose, SensorSpec

RES_M = 0.05
MARGIN_M = 0.5
FLOOR_TOL_M = 0.10
BODY_MIN_M, BODY_MAX_M = 0.10, 1.50
MAP_MAX_M = 3.0
VIEW_RADIUS_M = 1.0


@dataclass
class Instance:
    """One object. size = (width, depth, height) in the object's own frame (width along its
    local x, rotated by yaw into the world); z_min = bottom, height = top above the floor (m)."""

    id: int
    category: str | None
    center_xy: tuple[float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    z_min: float = 0.0
    height: float = 0.0
    kind: str = ""
    room: str | None = None
    view_points: list[Pose] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "id": self.id, "category": self.category, "kind": self.kind, "room": self.room,
            "center_xy": [round(v, 4) for v in self.center_xy], "size": [round(v, 4) for v in self.size],
            "yaw": round(self.yaw, 6), "z_min": round(self.z_min, 4), "height": round(self.height, 4),
            "view_points": [[round(p.x, 3), round(p.y, 3), round(p.heading, 4), round(p.elevation, 4)] for p in self.view_points],
        }


def grid_for_bounds(x0: float, y0: float, x1: float, y1: float, res: float = RES_M, margin: float = MARGIN_M) -> GridSpec:
    ox = math.floor((x0 - margin) / res) * res
    oy = math.floor((y0 - margin) / res) * res
    w = int(math.ceil((x1 + margin - ox) / res))
    h = int(math.ceil((y1 + margin - oy) / res))
    return GridSpec(height=h, width=w, metres_per_pixel=res, origin_x=round(ox, 6), origin_y=round(oy, 6))


def _cells(grid: GridSpec, pts: np.ndarray):
    r, c = grid.world_to_cell(pts[:, 0], pts[:, 1])
    ok = grid.in_bounds(r, c)
    return r[ok], c[ok], ok


# ---------------------------------------------------------------- the Scene


class Scene:
    """Triangle mesh + instance table + navigable grid; see the module docstring.

    Attributes: name, source ("house" | "mesh" | "topdown"), path (file it came from or None),
    categories (names; Observation.semantic indexes this list), instances (list[Instance], ids
    >= 1), grid (GridSpec, 5 cm, the scene plus a 0.5 m margin), and bool (H, W) layers on grid:
    navigable (agent radius applied, one component), floor, obstacle (0.10-1.50 m),
    map_obstacle (what the top-down map draws as obstacle); room_map (int16 room index, -1 none)
    + room_names for houses.
    Per face: triangles (F, 3, 3), face_instance (0 = structure), face_material, face_normal.
    """

    def __init__(
        self,
        name: str,
        triangles: np.ndarray,
        face_instance: np.ndarray,
        face_material: np.ndarray,
        face_yaw: np.ndarray,
        textures: np.ndarray,
        instances: list[Instance],
        categories: list[str],
        *,
        grid: GridSpec | None = None,
        room_map: np.ndarray | None = None,
        room_names: list[str] | None = None,
        agent_radius_m: float = AgentSpec().radius_m,
        camera_height_m: float = SensorSpec().camera_height_m,
        source: str = "",
    ) -> None:
        self.name = name
        self.source = source
        self.path: str | None = None
        self.triangles = np.ascontiguousarray(triangles, dtype=np.float64)
        self.face_instance = np.asarray(face_instance, np.int32)
        self.face_material = np.asarray(face_material, np.int32)
        self.textures = textures
        self.instances = instances
        self.categories = list(categories)
        self.agent_radius_m = agent_radius_m
        self.camera_height_m = camera_height_m
        if len(self.triangles) == 0:
            raise PlmdError(f"scene {name!r} has no triangles; check the scene file.")
        lo, hi = self.triangles.reshape(-1, 3).min(0), self.triangles.reshape(-1, 3).max(0)
        self.grid = grid or grid_for_bounds(lo[0], lo[1], hi[0], hi[1])
        self.room_map = room_map  # int16 (H, W) room index, -1 none; or None
        self.room_names = room_names or []
        self._by_id = {i.id: i for i in instances}
        max_id = max([0] + [i.id for i in instances])
        self.instance_category = np.full(max_id + 1, -1, np.int16)  # instance id -> index into categories
        for inst in instances:
            if inst.category is not None and inst.category in self.categories:
                self.instance_category[inst.id] = self.categories.index(inst.category)
        self._face_frames(np.asarray(face_yaw, np.float64))
        self._analyse()
        self._raycaster = None
        self._fmm_cache: OrderedDict = OrderedDict()
        self._compute_view_points()

    # -- derived per-face data for rendering
    def _face_frames(self, face_yaw: np.ndarray) -> None:
        t = self.triangles
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / np.maximum(norm, 1e-12)
        self.face_normal = n.astype(np.float32)
        # Texture frame: horizontal faces use the object's yaw, vertical faces (horizontal tangent, up).
        horiz = np.abs(n[:, 2]) > 0.7
        t1 = np.stack([-n[:, 1], n[:, 0], np.zeros(len(n))], axis=1)
        t1n = np.linalg.norm(t1, axis=1, keepdims=True)
        t1 = np.where(t1n > 1e-6, t1 / np.maximum(t1n, 1e-12), np.array([1.0, 0, 0]))
        t2 = np.tile(np.array([0.0, 0.0, 1.0]), (len(n), 1))
        c, s = np.cos(face_yaw), np.sin(face_yaw)
        t1[horiz] = np.stack([c, s, np.zeros_like(c)], axis=1)[horiz]
        t2[horiz] = np.stack([-s, c, np.zeros_like(c)], axis=1)[horiz]
        self.face_t1 = t1.astype(np.float32)
        self.face_t2 = t2.astype(np.float32)

    # -- floor, obstacles, navigable, label layers
    def _analyse(self) -> None:
        g = self.grid
        zlo = self.triangles[:, :, 2].min(axis=1)
        zhi = self.triangles[:, :, 2].max(axis=1)
        nz_f = self.face_normal[:, 2]
        useful = (
            ((zlo <= FLOOR_TOL_M) & (zhi >= -FLOOR_TOL_M) & (nz_f > 0.7))
            | ((zlo <= BODY_MAX_M) & (zhi >= BODY_MIN_M))
            | ((zlo <= MAP_MAX_M) & (zhi >= BODY_MIN_M) & (nz_f > -0.7))
            | (self.face_instance > 0)
        )
        # Vertical faces only need their footprint segment (edges) plus their height range;
        # the rest is sampled over its area.
        vertical = np.abs(nz_f) < 0.1
        f_area = np.nonzero(useful & ~vertical)[0]
        f_vert = np.nonzero(useful & vertical)[0]
        pa, ta = sample_triangles(self.triangles[f_area], g.metres_per_pixel * 0.7)  # <= 1 cell between samples
        pv, tv = sample_edges(self.triangles[f_vert], g.metres_per_pixel / 2)
        pts = np.concatenate([pa, pv])
        tri = np.concatenate([f_area[ta], f_vert[tv]])
        # Surfaces lying exactly on a cell border (5 cm-aligned walls) must not bleed into the
        # next cell: nudge each sample a hair into its solid (against the outward normal) and
        # towards its triangle's centre before binning.
        centre = self.triangles[tri].mean(axis=1)
        probe = pts - 1e-4 * self.face_normal[tri].astype(np.float64) + 1e-6 * (centre - pts)
        r, c, ok = _cells(g, probe)
        pts, tri = pts[ok], tri[ok]
        z, nz = pts[:, 2], nz_f[tri]
        is_vert = vertical[tri]
        t_lo, t_hi = zlo[tri], zhi[tri]
        floor = np.zeros(g.shape, bool)
        sel = (np.abs(z) <= FLOOR_TOL_M) & (nz > 0.7)
        floor[r[sel], c[sel]] = True
        body = np.zeros(g.shape, bool)
        in_body = np.where(is_vert, (t_lo <= BODY_MAX_M) & (t_hi >= BODY_MIN_M), (z >= BODY_MIN_M) & (z <= BODY_MAX_M))
        body[r[in_body], c[in_body]] = True
        map_obstacle = np.zeros(g.shape, bool)
        in_map = np.where(is_vert, (t_lo <= MAP_MAX_M) & (t_hi >= BODY_MIN_M), (z >= BODY_MIN_M) & (z <= MAP_MAX_M) & (nz > -0.7))
        map_obstacle[r[in_map], c[in_map]] = True
        # Floor with nothing at body height is passable, whatever hangs above it: a door lintel
        # must not close the doorway in the true map (a mapper's height band sees it open).
        map_obstacle &= ~(floor & ~body)
        map_obstacle |= body & floor
        self.floor = floor
        self.obstacle = body
        self.map_obstacle = map_obstacle
        clearance = ndimage.distance_transform_edt(~body) * g.metres_per_pixel
        free = floor & (clearance >= self.agent_radius_m + g.metres_per_pixel / 2)
        lab, n = ndimage.label(free)
        if n == 0:
            raise PlmdError(f"scene {self.name!r} has no navigable floor for a {self.agent_radius_m} m agent; check that the floor is at z = 0 with z up.")
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        self.navigable = lab == int(np.argmax(sizes))
        # Per-instance footprints; drawn lowest top first so the object on top wins in the map.
        inst = self.face_instance[tri]
        obj = inst > 0
        o_ids, o_r, o_c, o_pts = inst[obj], r[obj], c[obj], pts[obj]
        srt = np.argsort(o_ids, kind="stable")
        o_ids, o_r, o_c, o_pts = o_ids[srt], o_r[srt], o_c[srt], o_pts[srt]
        uniq, starts = np.unique(o_ids, return_index=True)
        ends = list(starts[1:]) + [len(o_ids)]
        self._footprints: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._inst_points: dict[int, np.ndarray] = {}
        for u, s0, s1 in zip(uniq, starts, ends):
            cells = np.unique(o_r[s0:s1] * g.width + o_c[s0:s1])
            self._footprints[int(u)] = (cells // g.width, cells % g.width)
            p = o_pts[s0:s1]
            self._inst_points[int(u)] = p[np.linspace(0, len(p) - 1, min(len(p), 24)).astype(int)]
        self._category_layer = np.full(g.shape, -1, np.int16)
        for ins in sorted(self.instances, key=lambda i: i.height):
            if ins.id in self._footprints:
                fr, fc = self._footprints[ins.id]
                self._category_layer[fr, fc] = self.instance_category[ins.id]

    def __getstate__(self):
        # The Embree scene is a C object; rebuild it lazily after unpickling (worker processes).
        state = dict(self.__dict__)
        state["_raycaster"] = None
        return state

    # -- public API
    def instance(self, instance_id: int) -> Instance:
        try:
            return self._by_id[int(instance_id)]
        except KeyError:
            raise PlmdError(f"scene {self.name!r} has no instance {instance_id}; see `plmd scenes show`.") from None

    def topdown_labels(self, palette) -> np.ndarray:
        """int16 (H, W) label grid on scene.grid in `palette` (plmd_cli.labelmap conventions)."""
        out = np.full(self.grid.shape, UNKNOWN, np.int16)
        out[self.floor] = FREE
        out[self.map_obstacle] = OBSTACLE
        lut = np.full(len(self.categories) + 1, OBSTACLE, np.int16)  # last entry: -1 (uncategorised)
        for k, name in enumerate(self.categories):
            try:
                lut[k] = CATEGORY_BASE + palette.category_index(name)
            except PlmdError:
                lut[k] = OBSTACLE  # a category the palette does not know draws as an obstacle
        has = self._category_layer >= 0
        out[has] = lut[self._category_layer[has]]
        return out

    def sample_start(self, rng: np.random.Generator) -> Pose:
        rows, cols = np.nonzero(self.navigable)
        k = int(rng.integers(len(rows)))
        x, y = self.grid.cell_to_world(rows[k], cols[k])
        return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)), 0.0)

    def is_navigable(self, x: float, y: float) -> bool:
        r, c = self.grid.world_to_cell(x, y)
        return bool(self.grid.in_bounds(r, c) and self.navigable[r, c])

    def nearest_navigable_cell(self, x: float, y: float, max_cells: int = 3):
        r, c = self.grid.world_to_cell(x, y)
        if self.grid.in_bounds(r, c) and self.navigable[r, c]:
            return r, c
        r0, r1 = max(r - max_cells, 0), min(r + max_cells + 1, self.grid.height)
        c0, c1 = max(c - max_cells, 0), min(c + max_cells + 1, self.grid.width)
        if r0 >= r1 or c0 >= c1:
            return None
        rr, cc = np.nonzero(self.navigable[r0:r1, c0:c1])
        if len(rr) == 0:
            return None
        d = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
        k = int(np.argmin(d))
        return int(rr[k] + r0), int(cc[k] + c0)

    def geodesic_field(self, targets_xy) -> np.ndarray:
        """(H, W) float64 geodesic metres to the nearest of `targets_xy` over navigable cells (inf elsewhere)."""
        import skfmm

        cells = [self.nearest_navigable_cell(float(x), float(y)) for x, y in np.atleast_2d(np.asarray(targets_xy, float))]
        cells = [c for c in cells if c is not None]
        key = tuple(sorted(set(cells)))
        if key in self._fmm_cache:
            self._fmm_cache.move_to_end(key)
            return self._fmm_cache[key]
        out = np.full(self.grid.shape, np.inf)
        if cells:
            phi = np.ones(self.grid.shape)
            for r, c in key:
                phi[r, c] = -1.0  # the zero contour passes half a cell around each target
            phi = np.ma.MaskedArray(phi, ~self.navigable)
            d = skfmm.distance(phi, dx=self.grid.metres_per_pixel)
            field_ = np.where(np.ma.getmaskarray(d), np.inf, np.ma.getdata(d))
            field_ = np.where(field_ < 0, 0.0, field_ + self.grid.metres_per_pixel / 2)
            for r, c in key:
                field_[r, c] = 0.0
            out = np.where(self.navigable, field_, np.inf)
        self._fmm_cache[key] = out
        if len(self._fmm_cache) > 16:
            self._fmm_cache.popitem(last=False)
        return out

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Shortest-path metres between two points on the navigable grid; inf if unreachable."""
        start = self.nearest_navigable_cell(float(a_xy[0]), float(a_xy[1]))
        if start is None:
            return math.inf
        d = self.geodesic_field([b_xy])[start]
        return float(d)

    @property
    def raycaster(self):
        if self._raycaster is None:
            from plmd_cli.world.raycast import RayCaster

            self._raycaster = RayCaster(self.triangles)
        return self._raycaster

    def summary(self) -> dict:
        from collections import Counter

        return {
            "name": self.name, "source": self.source, "grid": self.grid.to_dict(),
            "triangles": int(len(self.triangles)), "instances": len(self.instances),
            "categories": dict(sorted(Counter(i.category for i in self.instances if i.category).items())),
            "navigable_m2": round(float(self.navigable.sum()) * self.grid.metres_per_pixel**2, 2),
            "rooms": list(self.room_names),
        }

    # -- view points
    def _compute_view_points(self, stride: int = 2) -> None:
        """Navigable poses within 1 m of each categorised instance from which it is visible."""
        sensor = SensorSpec()
        half_vfov = math.atan(math.tan(math.radians(sensor.hfov_deg) / 2) * sensor.height / sensor.width)
        half_hfov = math.radians(sensor.hfov_deg) / 2
        g = self.grid
        pad = int(math.ceil(VIEW_RADIUS_M / g.metres_per_pixel)) + 1
        for ins in self.instances:
            ins.view_points = []
            if ins.category is None or ins.id not in self._inst_points:
                continue
            fr, fc = self.footprint_cells(ins.id)
            if len(fr) == 0:
                continue
            r0, r1 = max(fr.min() - pad, 0), min(fr.max() + pad + 1, g.height)
            c0, c1 = max(fc.min() - pad, 0), min(fc.max() + pad + 1, g.width)
            win = np.ones((r1 - r0, c1 - c0), bool)
            win[fr - r0, fc - c0] = False
            dist = ndimage.distance_transform_edt(win) * g.metres_per_pixel
            cand = (dist <= VIEW_RADIUS_M) & self.navigable[r0:r1, c0:c1]
            rr, cc = np.nonzero(cand)
            keep = ((rr + r0) % stride == 0) & ((cc + c0) % stride == 0)
            rr, cc = rr[keep] + r0, cc[keep] + c0
            if len(rr) == 0:
                continue
            xs, ys = g.cell_to_world(rr, cc)
            cam = np.stack([xs, ys, np.full(len(xs), self.camera_height_m)], axis=1)
            tg = self._inst_points[ins.id]
            origins = np.repeat(cam, len(tg), axis=0)
            ends = np.tile(tg, (len(cam), 1))
            vec = ends - origins
            dist_t = np.linalg.norm(vec, axis=1)
            dirs = vec / np.maximum(dist_t[:, None], 1e-9)
            hit_t, prim = self.raycaster.cast(origins, dirs, tfar=dist_t + 0.05)
            hit_inst = np.where(prim >= 0, self.face_instance[np.maximum(prim, 0)], 0)
            vis = (hit_inst == ins.id).reshape(len(cam), len(tg))
            # Face the object's centre; a visible target must lie inside the frame for some tilt.
            cx, cy = ins.center_xy
            heading = np.arctan2(cy - ys, cx - xs)
            bearing = np.arctan2(vec[:, 1], vec[:, 0]).reshape(len(cam), len(tg)) - heading[:, None]
            bearing = np.abs((bearing + np.pi) % (2 * np.pi) - np.pi)
            horiz = np.linalg.norm(vec[:, :2], axis=1).reshape(len(cam), len(tg))
            pitch = np.arctan2(vec[:, 2].reshape(len(cam), len(tg)), horiz)
            ok = vis & (bearing < half_hfov * 0.9)
            any_ok = ok.any(axis=1)
            p = np.where(ok, pitch, 0.0).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
            tilts = np.array([0.0, -math.pi / 6, math.pi / 6])
            best = np.argmin(np.abs(p[:, None] - tilts[None, :]), axis=1)
            elev = tilts[best]
            good = any_ok & (np.abs(p - elev) <= half_vfov * 0.9)
            ins.view_points = [Pose(float(xs[k]), float(ys[k]), float(heading[k]), float(elev[k])) for k in np.nonzero(good)[0]]

    def footprint_cells(self, instance_id: int):
        """Grid cells that any part of the instance covers."""
        return self._footprints.get(int(instance_id), (np.zeros(0, np.int64), np.zeros(0, np.int64)))
