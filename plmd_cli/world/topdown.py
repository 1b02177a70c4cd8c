"""Scenes from top-down semantic maps: .npy/.npz one-hot maps and visual label-map .png files.

Top-down semantic map (the layout of SemExp / PONI precomputed ObjectNav maps): a (C, H, W)
one-hot (or boolean / 0-1 float) array at 5 cm per cell; channel 0 = navigable floor, channels
1..C-1 = the SemExp categories in order (chair, couch, potted plant, bed, toilet, tv,
dining-table, oven, sink, refrigerator, book, clock, vase, cup, bottle). Row grows with y, column
with x (plmd_cli.core.grid). A .npz may carry `map` (or `semmap`), `origin` = (x, y) of cell
(0, 0)'s corner in metres, `resolution` (metres per cell) and `categories` (names of channels
1..); a bare .npy uses origin (0, 0) and 5 cm. Extrusion: every category cell becomes a column of
the category's typical height (TYPICAL_HEIGHT_M); cells that are neither floor nor category but
lie within 30 cm of one become 2.5 m walls; each connected blob of a category is one instance.

A visual label-map .png (plmd palette; row 0 = smallest y, origin (0, 0), 5 cm) works too: free
cells are the floor, category cells the objects, obstacle cells next to the floor become walls.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    DEFAULT_PALETTE,
    FREE,
    load_palette,
    read_label_map,
)
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, MeshBuilder, make_textures
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.types import AgentSpec

SEMEXP_CATEGORIES = [
    "chair", "couch", "potted plant", "bed", "toilet", "tv", "dining-table", "oven", "sink",
    "refrigerator", "book", "clock", "vase", "cup", "bottle",
]
# Typical top heights (m) for extruding a top-down map, from the furniture table (furniture.py).
TYPICAL_HEIGHT_M = {
    "chair": 0.88, "couch": 0.85, "potted plant": 0.80, "bed": 0.60, "toilet": 0.78, "tv": 1.15,
    "dining-table": 0.76, "oven": 0.92, "sink": 0.90, "refrigerator": 1.84, "book": 0.78,
    "clock": 0.90, "vase": 0.95, "cup": 0.85, "bottle": 0.95,
}
WALL_HEIGHT_M = 2.5
WALL_BAND_M = 0.30


def read_topdown_file(path: Path):
    """(one-hot bool (C, H, W), GridSpec, channel category names) from a .npy/.npz map."""
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                key = next((k for k in ("map", "semmap", "sem_map") if k in z.files), None)
                if key is None:
                    raise PlmdError(f"{path} has no `map` array (found {sorted(z.files)}); save the (C, H, W) map under the key `map`.")
                arr = np.asarray(z[key])
                origin = tuple(float(v) for v in z["origin"]) if "origin" in z.files else (0.0, 0.0)
                res = float(z["resolution"]) if "resolution" in z.files else 0.05
                cats = [str(c) for c in z["categories"]] if "categories" in z.files else None
        else:
            arr = np.load(path, allow_pickle=False)
            origin, res, cats = (0.0, 0.0), 0.05, None
    except PlmdError:
        raise
    except Exception as e:  # numpy raises many types for corrupt files
        raise PlmdError(f"{path} is not a readable .npy/.npz top-down map ({type(e).__name__}); save a (C, H, W) array with numpy.") from e
    if arr.ndim != 3 or arr.shape[0] < 2 or min(arr.shape[1:]) < 4:
        raise PlmdError(f"{path} holds an array of shape {arr.shape}; a top-down map must be (C, H, W) with channel 0 navigable and channels 1.. the categories.")
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool) or not np.isfinite(arr).all():
        raise PlmdError(f"{path} must hold finite numbers (one-hot 0/1), got dtype {arr.dtype}.")
    if not (0.005 <= res <= 1.0):
        raise PlmdError(f"{path} has resolution {res} m per cell; expected about 0.05.")
    n_cat = arr.shape[0] - 1
    cats = cats or SEMEXP_CATEGORIES[:n_cat]
    if len(cats) != n_cat:
        raise PlmdError(f"{path} has {n_cat} category channels but names {len(cats)} categories; give one name per channel 1..{n_cat} (SemExp has 15).")
    onehot = arr > 0.5
    if not onehot[0].any():
        raise PlmdError(f"{path} has no navigable cells in channel 0; channel 0 must mark the navigable floor.")
    grid = GridSpec(arr.shape[1], arr.shape[2], res, origin[0], origin[1])
    return onehot, grid, list(cats)


def scene_from_topdown(onehot: np.ndarray, grid: GridSpec, categories: list[str], *, name: str = "topdown",
                       agent_radius_m: float = AgentSpec().radius_m, seed: int = 0) -> Scene:
    """Extrude a (C, H, W) one-hot top-down map into walls and object columns."""
    palette = load_palette(DEFAULT_PALETTE)
    canon = []
    for c in categories:
        try:
            canon.append(palette.categories[palette.category_index(c)])
        except PlmdError:
            canon.append(c)
    scene_cats = list(palette.categories) + [c for c in canon if c not in palette.categories]
    C, H, W = onehot.shape
    res = grid.metres_per_pixel
    # One label per cell: the last category channel wins over earlier ones and over floor.
    cat_of = np.full((H, W), -1, np.int64)
    for k in range(1, C):
        cat_of[onehot[k]] = k - 1
    floor = onehot[0] | (cat_of >= 0)
    near = ndimage.distance_transform_edt(~floor) * res <= WALL_BAND_M
    wall = near & ~floor
    # Instances = connected blobs of one category.
    inst_of = np.zeros((H, W), np.int32)
    instances: list[Instance] = []
    for k in range(C - 1):
        lab, n = ndimage.label(cat_of == k, structure=np.ones((3, 3)))
        for j in range(1, n + 1):
            m = lab == j
            iid = len(instances) + 1
            inst_of[m] = iid
            rr, cc = np.nonzero(m)
            x0, y0 = grid.origin_x + cc.min() * res, grid.origin_y + rr.min() * res
            x1, y1 = grid.origin_x + (cc.max() + 1) * res, grid.origin_y + (rr.max() + 1) * res
            top = TYPICAL_HEIGHT_M.get(canon[k], 0.8)
            instances.append(Instance(iid, canon[k], ((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0, top), 0.0, 0.0, top, canon[k]))
    height = np.zeros((H, W))
    height[wall] = WALL_HEIGHT_M
    for ins in instances:
        height[inst_of == ins.id] = ins.height
    solid = wall | (inst_of > 0)

    mb = MeshBuilder()
    wall_mat = STRUCTURE_MATERIALS.index("wall")
    floor_mat = STRUCTURE_MATERIALS.index("floor_wood")
    n_struct = len(STRUCTURE_MATERIALS)
    rr, cc = np.nonzero(floor | wall)
    x0 = grid.origin_x + cc * res
    y0 = grid.origin_y + rr * res
    x1, y1 = x0 + res, y0 + res
    z0 = np.zeros_like(x0)

    def quads(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, inst, mat):
        a = np.stack([ax, ay, az], -1)
        b = np.stack([bx, by, bz], -1)
        c = np.stack([cx, cy, cz], -1)
        d = np.stack([dx, dy, dz], -1)
        tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        mb.add_faces(tris, np.concatenate([inst, inst]), np.concatenate([mat, mat]))

    # floor under every floor cell (z = 0, facing up)
    f = floor[rr, cc]
    quads(x0[f], y0[f], z0[f], x1[f], y0[f], z0[f], x1[f], y1[f], z0[f], x0[f], y1[f], z0[f],
          np.zeros(f.sum()), np.full(f.sum(), floor_mat))
    # column tops
    s = solid[rr, cc]
    hz = height[rr, cc]
    ids = inst_of[rr, cc]
    mats = np.where(ids > 0, n_struct + ids - 1, wall_mat)
    quads(x0[s], y0[s], hz[s], x1[s], y0[s], hz[s], x1[s], y1[s], hz[s], x0[s], y1[s], hz[s], ids[s], mats[s])
    # column sides wherever the neighbour is lower
    pad = np.pad(height, 1)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        nb = pad[1 + rr + dr, 1 + cc + dc]
        m = s & (hz > nb + 1e-6)
        if not m.any():
            continue
        lo, hi = nb[m], hz[m]
        if dr == 1:
            ax, ay, bx, by = x1[m], y1[m], x0[m], y1[m]
        elif dr == -1:
            ax, ay, bx, by = x0[m], y0[m], x1[m], y0[m]
        elif dc == 1:
            ax, ay, bx, by = x1[m], y0[m], x1[m], y1[m]
        else:
            ax, ay, bx, by = x0[m], y1[m], x0[m], y0[m]
        quads(ax, ay, lo, bx, by, lo, bx, by, hi, ax, ay, hi, ids[m], mats[m])
    tris, inst, mat, yaw = mb.arrays()
    m = int(round(0.5 / res))
    scene_grid = GridSpec(H + 2 * m, W + 2 * m, res, round(grid.origin_x - m * res, 6), round(grid.origin_y - m * res, 6))
    return Scene(name, tris, inst, mat, yaw, make_textures(len(instances), seed), instances, scene_cats,
                 grid=scene_grid, agent_radius_m=agent_radius_m, source="topdown")


def onehot_from_labels(labels: np.ndarray, palette) -> np.ndarray:
    """plmd label grid -> (1 + n, H, W) one-hot in the top-down layout (free -> channel 0).
    Obstacle cells stay in no channel, so the ones next to floor extrude into walls."""
    out = np.zeros((1 + palette.n, *labels.shape), bool)
    out[0] = labels == FREE
    for k in range(palette.n):
        out[1 + k] = labels == CATEGORY_BASE + k
    return out


def scene_from_topdown_file(path, *, agent_radius_m: float = AgentSpec().radius_m, palette: str | None = None) -> Scene:
    """A .npy/.npz one-hot map, or a visual label-map .png in `palette` (default plmd; origin (0, 0), 5 cm)."""
    path = Path(path)
    if path.suffix.lower() == ".png":
        pal = load_palette(palette or DEFAULT_PALETTE)
        labels = read_label_map(path, pal)
        onehot = onehot_from_labels(labels, pal)
        if not onehot[0].any():
            raise PlmdError(f"{path} has no free cells in palette {pal.name!r}; draw it with that palette or pass the right one.")
        grid = GridSpec(labels.shape[0], labels.shape[1], 0.05, 0.0, 0.0)
        return scene_from_topdown(onehot, grid, list(pal.categories), name=path.stem, agent_radius_m=agent_radius_m)
    onehot, grid, cats = read_topdown_file(path)
    return scene_from_topdown(onehot, grid, cats, name=path.stem, agent_radius_m=agent_radius_m)
