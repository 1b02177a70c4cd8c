"""Scene: a triangle mesh with per-face instance labels, an instance table, and a navigable grid.

Everything downstream (simulator, mapping ground truth, episodes, navigation metrics) uses this
type. Sources: a procedural house (`scene_from_house`), a mesh file or a top-down semantic map
(`plmd_cli.world.sources`), all through `load_scene(path)`.

Geometry analysis is generic (works for any mesh): the triangles are sampled every 2.5 cm and the
samples rasterised on the 5 cm grid:
- floor  = up-facing surface samples within 10 cm of z = 0;
- obstacle (for moving) = any sample with 0.10 m <= z <= 1.50 m (the agent's body);
- obstacle (for the top-down map) = any sample at z >= 0.10 m on a surface that is not facing
  down (a ceiling's underside is not an obstacle), up to 3 m;
- navigable = floor cells whose distance to the nearest moving-obstacle cell is at least the agent
  radius (plus half a cell), restricted to the largest 4-connected component.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.world.types import Pose, SensorSpec

RES_M = 0.05
MARGIN_M = 0.5
FLOOR_TOL_M = 0.10
BODY_MIN_M, BODY_MAX_M = 0.10, 1.50
MAP_MAX_M = 3.0
VIEW_RADIUS_M = 1.0
TEXTURE_SIZE = 32

STRUCTURE_MATERIALS = ("wall", "floor_wood", "floor_tile", "ceiling", "floor_carpet")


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


# ---------------------------------------------------------------- mesh building


_UNIT_BOX_TRIS = np.array(
    [
        [0, 2, 1], [0, 3, 2],  # bottom z0 (faces down)
        [4, 5, 6], [4, 6, 7],  # top z1
        [0, 1, 5], [0, 5, 4],  # y0
        [2, 3, 7], [2, 7, 6],  # y1
        [1, 2, 6], [1, 6, 5],  # x1
        [3, 0, 4], [3, 4, 7],  # x0
    ]
)


def box_triangles(box, yaw: float = 0.0, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(12, 3, 3) triangles of an axis-aligned local box (x0, y0, z0, x1, y1, z1), rotated by yaw about z."""
    x0, y0, z0, x1, y1, z1 = box
    corners = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],
        dtype=np.float64,
    )
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    corners = corners @ rot.T + np.asarray(offset, dtype=np.float64)
    return corners[_UNIT_BOX_TRIS]


class MeshBuilder:
    """Collects triangles with per-face instance id, material and texture-frame yaw."""

    def __init__(self) -> None:
        self.tris: list[np.ndarray] = []
        self.inst: list[np.ndarray] = []
        self.mat: list[np.ndarray] = []
        self.yaw: list[np.ndarray] = []

    def add(self, tris: np.ndarray, instance: int, material: int, yaw: float = 0.0) -> None:
        n = len(tris)
        self.tris.append(np.asarray(tris, dtype=np.float64))
        self.inst.append(np.full(n, instance, np.int32))
        self.mat.append(np.full(n, material, np.int32))
        self.yaw.append(np.full(n, yaw, np.float64))

    def add_box(self, box, instance: int, material: int, yaw: float = 0.0, offset=(0.0, 0.0, 0.0)) -> None:
        self.add(box_triangles(box, yaw, offset), instance, material, yaw)

    def add_quad(self, corners, instance: int, material: int) -> None:
        c = np.asarray(corners, dtype=np.float64)
        self.add(np.stack([c[[0, 1, 2]], c[[0, 2, 3]]]), instance, material)

    def arrays(self):
        return (np.concatenate(self.tris), np.concatenate(self.inst), np.concatenate(self.mat), np.concatenate(self.yaw))


def make_textures(n_instances: int, seed: int) -> np.ndarray:
    """(len(STRUCTURE_MATERIALS) + n_instances, 32, 32, 3) uint8 texture atlas.

    Structure materials are low-contrast; each instance gets its own random block pattern over a
    random base colour, so keypoints (ORB/SIFT) on one instance do not match another.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E47]))
    n_struct = len(STRUCTURE_MATERIALS)
    tex = np.zeros((n_struct + n_instances, TEXTURE_SIZE, TEXTURE_SIZE, 3), np.float32)
    base = {"wall": (215, 210, 198), "floor_wood": (150, 110, 75), "floor_tile": (190, 190, 185),
            "ceiling": (235, 235, 235), "floor_carpet": (120, 125, 140)}
    for i, name in enumerate(STRUCTURE_MATERIALS):
        noise = rng.normal(0, 6 if name != "floor_tile" else 3, (TEXTURE_SIZE, TEXTURE_SIZE, 1))
        tex[i] = np.asarray(base[name], np.float32) + noise
        if name == "floor_wood":  # planks: bands of slightly different tone
            tex[i] += np.repeat(rng.normal(0, 12, (8, 1, 1)), 4, 0)
        if name == "floor_tile":  # grout lines
            tex[i][::16, :, :] -= 45
            tex[i][:, ::16, :] -= 45
    for k in range(n_instances):
        hsv_base = rng.uniform(40, 220, 3)
        # coarse blocks (8 cm) give keypoints at their corners; a few bright / dark marks make
        # the pattern unique and non-repeating within one 64 cm tile.
        blocks = rng.uniform(-70, 70, (8, 8, 3))
        pattern = np.kron(blocks, np.ones((4, 4, 1)))
        fine = rng.normal(0, 14, (TEXTURE_SIZE, TEXTURE_SIZE, 3))
        for _ in range(6):
            r, c = rng.integers(0, TEXTURE_SIZE - 3, 2)
            pattern[r : r + 3, c : c + 3] = rng.choice([-110.0, 110.0])
        tex[n_struct + k] = hsv_base + pattern + fine
    return np.clip(tex, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------- sampling / rasterising


def sample_triangles(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points covering each triangle at most `spacing` apart along its two edges from vertex 0,
    and their triangle index. Point count follows the area, so thin triangles stay cheap."""
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    ka = np.clip(np.ceil(np.linalg.norm(e1, axis=1) / spacing), 1, 4000).astype(np.int64)
    kb = np.clip(np.ceil(np.linalg.norm(e2, axis=1) / spacing), 1, 4000).astype(np.int64)
    counts = (ka + 1) * (kb + 1)
    tri = np.repeat(np.arange(len(tris)), counts)
    start = np.repeat(np.cumsum(counts) - counts, counts)
    j = np.arange(len(tri)) - start
    a = (j // (kb[tri] + 1)) / ka[tri]
    b = (j % (kb[tri] + 1)) / kb[tri]
    keep = a + b <= 1.0 + 1e-9
    tri, a, b = tri[keep], a[keep], b[keep]
    pts = tris[tri, 0] + a[:, None] * e1[tri] + b[:, None] * e2[tri]
    return pts, tri


def sample_edges(tris: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along the three edges of each triangle (enough for vertical faces, whose
    top-down footprint is a segment), and their triangle index."""
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    pts, idx = [], []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = tris[:, b] - tris[:, a]
        k = np.clip(np.ceil(np.linalg.norm(e[:, :2], axis=1) / spacing), 1, 4000).astype(np.int64)
        tri = np.repeat(np.arange(len(tris)), k + 1)
        start = np.repeat(np.cumsum(k + 1) - (k + 1), k + 1)
        t = (np.arange(len(tri)) - start) / k[tri]
        pts.append(tris[tri, a] + t[:, None] * e[tri])
        idx.append(tri)
    return np.concatenate(pts), np.concatenate(idx)


def grid_for_bounds(x0: float, y0: float, x1: float, y1: float, res: float = RES_M, margin: float = MARGIN_M) -> GridSpec:
    ox = math.floor((x0 - margin) / res) * res
    oy = math.floor((y0 - margin) / res) * res
    w = int(math.ceil((x1 + margin - ox) / res))
    h = int(math.ceil((y1 + margin - oy) / res))
    return GridSpec(height=h, width=w, resolution_m=res, origin_x=round(ox, 6), origin_y=round(oy, 6))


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
    map_obstacle (what the top-down map draws as obstacle); instance_map (int32, top-most
    instance id per cell, 0 none); room_map (int16 room index, -1 none) + room_names for houses.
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
        agent_radius_m: float = 0.18,
        camera_height_m: float = 0.88,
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
        pa, ta = sample_triangles(self.triangles[f_area], g.resolution_m * 0.7)  # <= 1 cell between samples
        pv, tv = sample_edges(self.triangles[f_vert], g.resolution_m / 2)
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
        clearance = ndimage.distance_transform_edt(~body) * g.resolution_m
        free = floor & (clearance >= self.agent_radius_m + g.resolution_m / 2)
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
        self.instance_map = np.zeros(g.shape, np.int32)
        for ins in sorted(self.instances, key=lambda i: i.height):
            if ins.id in self._footprints:
                fr, fc = self._footprints[ins.id]
                self.instance_map[fr, fc] = ins.id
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
        from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN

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

    def _nearest_navigable_cell(self, x: float, y: float, max_cells: int = 3):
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

        cells = [self._nearest_navigable_cell(float(x), float(y)) for x, y in np.atleast_2d(np.asarray(targets_xy, float))]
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
            d = skfmm.distance(phi, dx=self.grid.resolution_m)
            field_ = np.where(np.ma.getmaskarray(d), np.inf, np.ma.getdata(d))
            field_ = np.where(field_ < 0, 0.0, field_ + self.grid.resolution_m / 2)
            for r, c in key:
                field_[r, c] = 0.0
            out = np.where(self.navigable, field_, np.inf)
        self._fmm_cache[key] = out
        if len(self._fmm_cache) > 16:
            self._fmm_cache.popitem(last=False)
        return out

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Shortest-path metres between two points on the navigable grid; inf if unreachable."""
        start = self._nearest_navigable_cell(float(a_xy[0]), float(a_xy[1]))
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

    def room_at(self, x: float, y: float) -> str | None:
        if self.room_map is None:
            return None
        r, c = self.grid.world_to_cell(x, y)
        if not self.grid.in_bounds(r, c) or self.room_map[r, c] < 0:
            return None
        return self.room_names[self.room_map[r, c]]

    def summary(self) -> dict:
        from collections import Counter

        return {
            "name": self.name, "source": self.source, "grid": self.grid.to_dict(),
            "triangles": int(len(self.triangles)), "instances": len(self.instances),
            "categories": dict(sorted(Counter(i.category for i in self.instances if i.category).items())),
            "navigable_m2": round(float(self.navigable.sum()) * self.grid.resolution_m**2, 2),
            "rooms": list(self.room_names),
        }

    # -- view points
    def _compute_view_points(self, stride: int = 2) -> None:
        """Navigable poses within 1 m of each categorised instance from which it is visible."""
        sensor = SensorSpec()
        half_vfov = math.atan(math.tan(math.radians(sensor.hfov_deg) / 2) * sensor.height / sensor.width)
        half_hfov = math.radians(sensor.hfov_deg) / 2
        g = self.grid
        pad = int(math.ceil(VIEW_RADIUS_M / g.resolution_m)) + 1
        for ins in self.instances:
            ins.view_points = []
            if ins.category is None or ins.id not in self._inst_points:
                continue
            fr, fc = self._footprint_cells(ins.id)
            if len(fr) == 0:
                continue
            r0, r1 = max(fr.min() - pad, 0), min(fr.max() + pad + 1, g.height)
            c0, c1 = max(fc.min() - pad, 0), min(fc.max() + pad + 1, g.width)
            win = np.ones((r1 - r0, c1 - c0), bool)
            win[fr - r0, fc - c0] = False
            dist = ndimage.distance_transform_edt(win) * g.resolution_m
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

    def _footprint_cells(self, instance_id: int):
        """Grid cells that any part of the instance covers."""
        return self._footprints.get(int(instance_id), (np.zeros(0, np.int64), np.zeros(0, np.int64)))


# ---------------------------------------------------------------- sources


def scene_from_house(house, *, agent_radius_m: float = 0.18, name: str | None = None) -> Scene:
    """Mesh a procedural House (walls with door openings, floors, ceilings, furniture parts)."""
    from plmd_cli.labelmap import DEFAULT_PALETTE, load_palette
    from plmd_cli.world.house import wall_rect

    categories = list(load_palette(DEFAULT_PALETTE).categories)
    mb = MeshBuilder()
    wall_m = STRUCTURE_MATERIALS.index("wall")
    floor_mat = {"kitchen": "floor_tile", "bathroom": "floor_tile", "bedroom": "floor_carpet"}
    h = house.wall_height
    for room in house.rooms:
        x0, y0, x1, y1 = room.rect
        mat = STRUCTURE_MATERIALS.index(floor_mat.get(room.type, "floor_wood"))
        mb.add_box((x0, y0, -0.05, x1, y1, 0.0), 0, mat)
        # Ceiling: one quad facing down, so rays from below see it and the top-down map ignores it.
        mb.add_quad([(x0, y0, h), (x0, y1, h), (x1, y1, h), (x1, y0, h)], 0, STRUCTURE_MATERIALS.index("ceiling"))
    for w in house.walls:
        x0, y0, x1, y1 = wall_rect(w)
        mb.add_box((x0, y0, 0.0, x1, y1, w.height), 0, wall_m)
    for d in house.doors:  # lintel above each opening
        t = 0.1
        if d.axis == "x":
            box = (d.x - d.width / 2, d.y - t, d.height, d.x + d.width / 2, d.y + t, h)
        else:
            box = (d.x - t, d.y - d.width / 2, d.height, d.x + t, d.y + d.width / 2, h)
        mb.add_box(box, 0, wall_m)
    n_struct = len(STRUCTURE_MATERIALS)
    instances = []
    room_by_id = {r.id: r.name or r.type for r in house.rooms}
    for o in house.objects:
        for part in o.part_boxes():
            mb.add_box(part, o.id, n_struct + o.id - 1, o.yaw, (o.x, o.y, o.z))
        instances.append(
            Instance(o.id, o.category, (o.x, o.y), (o.width, o.depth, o.height), o.yaw, o.z, o.z + o.height, o.kind, room_by_id.get(o.room))
        )
    tris, inst, mat, yaw = mb.arrays()
    textures = make_textures(max([0] + [o.id for o in house.objects]), house.seed)
    bx0, by0, bx1, by1 = house.bounds
    grid = grid_for_bounds(bx0, by0, bx1, by1)
    room_map = np.full(grid.shape, -1, np.int16)
    names = []
    for k, room in enumerate(house.rooms):
        x0, y0, x1, y1 = room.rect
        r0, c0 = grid.world_to_cell(x0, y0)
        r1, c1 = grid.world_to_cell(x1 - 1e-6, y1 - 1e-6)
        room_map[r0 : r1 + 1, c0 : c1 + 1] = k
        names.append(room.name or room.type)
    return Scene(
        name or f"house-{house.seed:06d}", tris, inst, mat, yaw, textures, instances, categories,
        grid=grid, room_map=room_map, room_names=names, agent_radius_m=agent_radius_m, source="house",
    )


def generate_scene(seed: int, **options) -> Scene:
    from plmd_cli.world.house import generate_house

    return scene_from_house(generate_house(seed, **options))


def load_scene(path, *, agent_radius_m: float = 0.18) -> Scene:
    """A Scene from a house JSON, a mesh (.glb/.gltf/.obj/.ply with a category table), or a
    top-down semantic map (.npy/.npz one-hot, or a visual label-map .png in the plmd palette)."""
    path = Path(path)
    if not path.exists():
        raise PlmdError(f"scene file {path} does not exist; generate houses with `plmd scenes generate`.")
    suffix = path.suffix.lower()
    if suffix not in (".json", ".npy", ".npz", ".png", ".glb", ".gltf", ".obj", ".ply"):
        raise PlmdError(f"scene file {path} has an unknown type {suffix!r}; use a house .json, a mesh (.glb/.obj/.ply) or a top-down map (.npy/.npz, or a label-map .png).")
    if suffix == ".json":
        from plmd_cli.world.house import House

        scene = scene_from_house(House.load(path), agent_radius_m=agent_radius_m, name=path.stem)
    elif suffix in (".npy", ".npz", ".png"):
        from plmd_cli.world.sources import scene_from_topdown_file

        scene = scene_from_topdown_file(path, agent_radius_m=agent_radius_m)
    else:
        from plmd_cli.world.sources import scene_from_mesh_file

        scene = scene_from_mesh_file(path, agent_radius_m=agent_radius_m)
    scene.path = str(path)
    return scene
