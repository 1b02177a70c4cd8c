"""Scenes built from top-down layers (plmd_cli.world.topdown_layers says how a map becomes layers):
the floor and obstacle columns the ray caster renders, objects as solid columns of their typical
height, and the reverse: a scene exported as a SemExp / PONI style one-hot map."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    DEFAULT_PALETTE,
    FREE,
    OBSTACLE,
    UNKNOWN,
    Layout,
    canonical_category,
    get_layout,
    load_palette,
    read_label_map,
    read_layout_array,
)
from plmd_cli.labelmap.io import TENSOR_SUFFIXES, write_map_tensor
from plmd_cli.labelmap.layouts import (
    AGENT,
    EXPLORED,
    IGNORE,
    NAVIGABLE,
    OBSTACLE_ROLE,
    PAST,
    TENSOR,
    WALL,
)
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, MeshBuilder, make_textures
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.topdown_layers import (
    FURNITURE_HEIGHT_M,
    IMAGE_METRES_PER_PIXEL,
    OBJECT_GAP_HEIGHT_M,
    WALL_HEIGHT_M,
    TopdownLayers,
    layers_from_array,
    layers_from_labels,
    layers_from_onehot,
    object_height,
)
from plmd_cli.world.types import AgentSpec, Pose


class TopdownScene(Scene):
    """A Scene whose navigable area is the map's (every piece, no second erosion) rather than one
    derived from its extruded geometry, whose episodes start in the largest piece, and which
    carries the map's quality report."""

    def __init__(self, *args, layers: TopdownLayers, **kwargs) -> None:
        self.layer_navigable = layers.navigable
        self.start_region = layers.start_region
        self.quality = dict(layers.quality)
        super().__init__(*args, **kwargs)

    def _analyse(self) -> None:
        super()._analyse()
        self.navigable = self.layer_navigable

    def sample_start(self, rng: np.random.Generator) -> Pose:
        rows, cols = np.nonzero(self.start_region)
        k = int(rng.integers(len(rows)))
        x, y = self.grid.cell_to_world(rows[k], cols[k])
        return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)), 0.0)

    def summary(self) -> dict:
        return {**super().summary(), "quality": self.quality}


def scene_from_layers(layers: TopdownLayers, *, name: str = "topdown", agent_radius_m: float = AgentSpec().radius_m,
                      seed: int = 0) -> TopdownScene:
    """Extrude layers into a mesh: floor quads, wall and furniture columns, object columns."""
    palette = load_palette(DEFAULT_PALETTE)
    canon = [canonical_category(c, palette) for c in layers.names]
    scene_cats = list(palette.categories) + [c for c in dict.fromkeys(canon) if c not in palette.categories]
    grid = layers.grid
    H, W = grid.shape
    res = grid.metres_per_pixel
    inst_of = np.zeros((H, W), np.int32)
    instances: list[Instance] = []
    for k in range(len(layers.names)):
        lab, _ = ndimage.label(layers.cat_of == k, structure=np.ones((3, 3)))
        for j, sl in enumerate(ndimage.find_objects(lab), start=1):
            m = lab[sl] == j
            iid = len(instances) + 1
            inst_of[sl][m] = iid
            (r0, r1), (c0, c1) = (sl[0].start, sl[0].stop), (sl[1].start, sl[1].stop)
            x0, y0 = grid.origin_x + c0 * res, grid.origin_y + r0 * res
            x1, y1 = grid.origin_x + c1 * res, grid.origin_y + r1 * res
            top = object_height(layers.names[k])
            instances.append(Instance(iid, canon[k], ((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0, top), 0.0, 0.0,
                                      top, canon[k]))
    height = np.zeros((H, W))
    height[layers.obstacle] = FURNITURE_HEIGHT_M
    if layers.low is not None:
        height[layers.low] = OBJECT_GAP_HEIGHT_M  # the gap of an object the floor stops short of
    height[layers.structure] = WALL_HEIGHT_M
    for ins in instances:
        height[inst_of == ins.id] = ins.height
    solid = layers.obstacle | (inst_of > 0)
    tris, inst, mat, yaw = _columns(grid, layers.floor & ~solid, solid, height, inst_of)
    return TopdownScene(name, tris, inst, mat, yaw, make_textures(len(instances), seed), instances, scene_cats,
                        grid=grid, agent_radius_m=agent_radius_m, source="topdown", layers=layers)


def _columns(grid: GridSpec, floor: np.ndarray, solid: np.ndarray, height: np.ndarray, inst_of: np.ndarray):
    """Triangles: a floor quad per floor cell, a top per solid cell, sides where the neighbour is lower."""
    mb = MeshBuilder()
    res = grid.metres_per_pixel
    wall_mat = STRUCTURE_MATERIALS.index("wall")
    floor_mat = STRUCTURE_MATERIALS.index("floor_wood")
    n_struct = len(STRUCTURE_MATERIALS)
    rr, cc = np.nonzero(floor | solid)
    x0 = grid.origin_x + cc * res
    y0 = grid.origin_y + rr * res
    x1, y1 = x0 + res, y0 + res
    z0 = np.zeros_like(x0)

    def quads(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz, inst, mat):
        a, b = np.stack([ax, ay, az], -1), np.stack([bx, by, bz], -1)
        c, d = np.stack([cx, cy, cz], -1), np.stack([dx, dy, dz], -1)
        tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        mb.add_faces(tris, np.concatenate([inst, inst]), np.concatenate([mat, mat]))

    f = floor[rr, cc]
    quads(x0[f], y0[f], z0[f], x1[f], y0[f], z0[f], x1[f], y1[f], z0[f], x0[f], y1[f], z0[f],
          np.zeros(f.sum()), np.full(f.sum(), floor_mat))
    s = solid[rr, cc]
    hz = height[rr, cc]
    ids = inst_of[rr, cc]
    mats = np.where(ids > 0, n_struct + ids - 1, wall_mat)
    quads(x0[s], y0[s], hz[s], x1[s], y0[s], hz[s], x1[s], y1[s], hz[s], x0[s], y1[s], hz[s], ids[s], mats[s])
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
    return mb.arrays()


def scene_from_topdown(onehot: np.ndarray, grid: GridSpec, categories: list[str], *, name: str = "topdown",
                       agent_radius_m: float = AgentSpec().radius_m, seed: int = 0,
                       navigable_eroded_m: float = 0.0) -> TopdownScene:
    """A scene from a (1 + n, H, W) one-hot map: channel 0 navigable (eroded by
    `navigable_eroded_m`, 0 = it is the floor), channels 1.. the `categories`."""
    onehot = np.asarray(onehot) > 0.5
    cat_of = np.full(onehot.shape[1:], -1, np.int16)
    for k in range(1, onehot.shape[0]):
        cat_of[onehot[k]] = k - 1
    layers = layers_from_onehot(onehot[0], np.zeros(onehot.shape[1:], bool), cat_of, list(categories), grid,
                                eroded_m=navigable_eroded_m, agent_radius_m=agent_radius_m, source=name)
    return scene_from_layers(layers, name=name, agent_radius_m=agent_radius_m, seed=seed)


def scene_from_topdown_file(path, *, agent_radius_m: float = AgentSpec().radius_m, palette: str | None = None,
                            layout: str | Layout | None = None, metres_per_pixel: float | None = None) -> TopdownScene:
    """A scene from a .npy/.npz map in any layout, or a visual label-map image in `palette`
    (default plmd; origin (0, 0), cells of `metres_per_pixel`, default 5 cm)."""
    path = Path(path)
    pal = load_palette(palette or DEFAULT_PALETTE)
    if path.suffix.lower() in TENSOR_SUFFIXES:
        layers = layers_from_array(read_layout_array(path, pal, layout), pal, metres_per_pixel=metres_per_pixel,
                                   agent_radius_m=agent_radius_m)
    else:
        labels = read_label_map(path, pal)
        if not (labels == FREE).any():
            raise PlmdError(f"{path} has no free cells in palette {pal.name!r}; draw it with that palette or pass the right one.")
        grid = GridSpec(labels.shape[0], labels.shape[1], metres_per_pixel or IMAGE_METRES_PER_PIXEL, 0.0, 0.0)
        layers = layers_from_labels(labels, pal, grid, agent_radius_m=agent_radius_m, source=str(path))
    return scene_from_layers(layers, name=path.stem, agent_radius_m=agent_radius_m)


# ---- export ----------------------------------------------------------------------------------


def export_layout(scene: Scene, layout: str | Layout, *, speckle: float = 0.05, seed: int = 0,
                  palette=None) -> tuple[np.ndarray, dict]:
    """A scene's true map as a (C, H, W) uint8 array in `layout`, on scene.grid, as that stack
    would have written it: a top-down layout's navigable layer is the floor eroded by the
    layout's radius (every piece) with a share `speckle` of its cells dropped at random, as
    sampling a navmesh leaves them. Returns the array and {"unexported": {category: cells}}
    (categories no channel takes, drawn in the wall channels if the layout has any)."""
    pal = load_palette(palette or DEFAULT_PALETTE)
    lay = get_layout(layout, pal)
    if not 0.0 <= speckle < 0.5:
        raise PlmdError(f"--speckle must lie in [0, 0.5) (got {speckle}); SemExp-like maps have a few per cent.")
    labels = scene.topdown_labels(pal)
    res = scene.grid.metres_per_pixel
    obstacle = labels == OBSTACLE
    out = np.zeros((lay.n_channels, *labels.shape), np.uint8)
    taken = np.zeros(labels.shape, bool)
    for ch, name in lay.categories():
        k = pal.find_category(name)
        if k is not None:
            out[ch] = labels == CATEGORY_BASE + k
            taken |= out[ch] > 0
    left = (labels >= CATEGORY_BASE) & ~taken
    unexported = {pal.categories[int(v) - CATEGORY_BASE]: int(c) for v, c in zip(*np.unique(labels[left], return_counts=True))}
    for ch, role in enumerate(lay.channels):
        if role in (WALL, OBSTACLE_ROLE):
            out[ch] = obstacle | left
            if lay.kind == "partial":
                out[ch] |= taken  # a mapper's occupancy includes the objects (labelmap.convert)
        elif role == EXPLORED:
            out[ch] = labels != UNKNOWN
        elif role == NAVIGABLE:
            free = scene.floor & ~obstacle & (labels < CATEGORY_BASE)
            if lay.navigable_eroded_m > 0:
                clearance = ndimage.distance_transform_edt(~scene.obstacle) * res
                free = scene.floor & (clearance >= lay.navigable_eroded_m + res / 2)
            drop = np.random.default_rng(seed).random(free.shape) < speckle
            out[ch] = free & ~drop
        elif role in (AGENT, PAST, IGNORE):
            pass
    return out, {"unexported": unexported, "layout": lay.name}


def write_layout_file(path, array: np.ndarray, layout: Layout, grid: GridSpec) -> Path:
    """.npy: the bare array (its layout comes from its channel count, 5 cm from the layout);
    .npz: the array under `map` with metres_per_pixel, origin and the layout (name or JSON)."""
    path = Path(path)
    registered = layout.source == "registry" or layout.name == TENSOR
    name = layout.name if registered else json.dumps(layout.to_dict())  # a user layout travels with the file
    if path.suffix.lower() == ".npz":
        return write_map_tensor(path, array, metres_per_pixel=grid.metres_per_pixel,
                                origin=(grid.origin_x, grid.origin_y), layout=name)
    return write_map_tensor(path, array)
