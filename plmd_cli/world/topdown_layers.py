"""Layers (floor, navigable, obstacles, objects) from top-down maps: .npy/.npz arrays in any layout
(plmd_cli.labelmap.layouts: SemExp, PONI, plmd's tensor, a JSON layout) and label-map images.

A one-hot top-down map (SemExp, PONI) says where the robot can stand, not where the walls are.
The rules that turn it into layers (floor, navigable, obstacles, objects), in order:

1. speckle: a navigable layer sampled from a navmesh has one-cell holes; a binary closing with
   a 3 x 3 square (SPECKLE_CLOSING) fills holes and gaps up to 2 cells (10 cm) wide, narrower
   than any obstacle an eroded layer can show (erosion widens an obstacle by twice the radius);
2. the eroded margin: when the layout says the layer is eroded by r (semexp16, poni: 0.18 m),
   the floor is the layer dilated by a disc of round(r / cell) cells, minus objects and walls,
   and the navigable area is the layer itself: no second erosion. A layer that is not eroded is
   the floor, and the navigable area is that floor eroded by the agent radius, as Scene does;
3. walls only where the map says non-navigable: the footprint is floor + objects + wall
   channel, closed with a 0.5 m disc (so a counter or wardrobe against a wall is filled in),
   holes filled; its cells that are neither floor nor object, plus a 0.1 m band around it, are
   obstacles. An obstacle piece that reaches the band is structure (2.5 m walls), a free-standing
   one is furniture of unknown kind (0.8 m);
   except the gap of an object the floor does not reach, against the outer wall (a tv on its
   stand: the eroded layer stops short of it): its unlabelled cells outside the footprint that
   floor and walls alone would close (the object pulls the outline out: they are room, not the
   wall band; a wall between two floors is always inside it), on a short way from the floor to
   the object (distance to floor + to object <= OBJECT_GAP_M + one cell), are low furniture
   (OBJECT_GAP_HEIGHT_M), below the camera and the object's top, and do not carry the wall band
   into the room. Cells the map marks wall or obstacle stay as they are;
4. objects solid: each connected blob of a category is one instance, a column of the category's
   typical height with no floor inside (a tall object's inside must not be walkable);
5. every navigable piece (4-connected) is kept; episodes start in the largest.

`TopdownLayers.quality` reports navigable area, footprint, their ratio and the pieces (shown by
`plmd scenes show`, returned by `plmd collect --scene-dir`). A scene is refused, in one
sentence, when its navigable area is under MIN_NAVIGABLE_SHARE of the footprint or its
navigable layer covers most of the map's border (the channel holds out-of-bounds instead).

Label-map images and partial maps (plmd palette unless told; images: origin (0, 0), 5 cm):
free cells are the floor, obstacle cells the walls and furniture as drawn, category cells the
objects; unknown cells stay empty. Row grows with y, column with x (plmd_cli.core.grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
    LayoutArray,
    canonical_category,
    category_labels,
    load_palette,
    partial_to_labels,
    read_label_map,
    read_layout_array,
)
from plmd_cli.labelmap.io import TENSOR_SUFFIXES
from plmd_cli.labelmap.layouts import NAVIGABLE, OBSTACLE_ROLE, WALL
from plmd_cli.labelmap.palette import normalise_name
from plmd_cli.world.types import AgentSpec

SPECKLE_CLOSING = np.ones((3, 3), bool)
FOOTPRINT_CLOSING_M = 0.5
WALL_BAND_M = 0.10
WALL_HEIGHT_M = 2.5
FURNITURE_HEIGHT_M = 0.8
MIN_NAVIGABLE_SHARE = 0.10  # exported procedural houses: 0.42-0.62; the broken scenes of issue 14: ~0.01
MAX_BORDER_SHARE = 0.5
IMAGE_METRES_PER_PIXEL = 0.05  # label-map images state no scale: plmd's 5 cm cells
# Typical top heights (m) for extruding objects, from the furniture table (furniture.py), by
# normalised name; other categories get DEFAULT_OBJECT_HEIGHT_M.
TYPICAL_HEIGHT_M = {
    "chair": 0.88, "couch": 0.85, "potted plant": 0.80, "bed": 0.60, "toilet": 0.78, "tv": 1.15,
    "dining table": 0.76, "oven": 0.92, "sink": 0.90, "refrigerator": 1.84, "book": 0.78,
    "clock": 0.90, "vase": 0.95, "cup": 0.85, "bottle": 0.95, "cabinet": 0.90, "chest of drawers": 0.90,
    "counter": 0.90, "bathtub": 0.55, "shower": 2.0, "stool": 0.45, "fireplace": 1.0,
}
DEFAULT_OBJECT_HEIGHT_M = 0.8
# Issue 31: in SemExp / PONI maps the eroded navigable layer stops 0.2-0.4 m short of many objects
# against a wall (a tv on its stand, a bottle on a dresser: unlabelled furniture under or beside
# the object); the 0.18 m margin gives part of it back, and the rest joined the wall band, so
# the object was walled in by 2.5 m structure and seen from nowhere. Up to OBJECT_GAP_M past the
# floor (0.2 m: a navigable layer up to 0.4 m short) such cells are low furniture instead: lower
# than the camera (0.88 m) and than every object's typical top, still an obstacle (not walkable,
# mapped as obstacle above the mapper's 0.25 m band). On semexp16 exports of houses 0-9 (126
# objects the source sees and the import did not), 0.2 m gives 43 view points, 41 of them only in
# rooms the source sees them from (3 % of their points elsewhere); 0.3 m: 55, 49 and 5 %.
OBJECT_GAP_M = 0.2
OBJECT_GAP_HEIGHT_M = 0.4


def _dilate(mask: np.ndarray, r: float) -> np.ndarray:
    """Cells within centre distance r (cells) of the mask: a disc, as mapping.disc.disk."""
    return ndimage.distance_transform_edt(~mask) <= r


def _erode(mask: np.ndarray, r: float) -> np.ndarray:
    return ndimage.distance_transform_edt(mask) > r


def object_height(name: str) -> float:
    plmd = load_palette(DEFAULT_PALETTE)
    for key in (normalise_name(name), normalise_name(canonical_category(name, plmd))):
        if key in TYPICAL_HEIGHT_M:
            return TYPICAL_HEIGHT_M[key]
    return DEFAULT_OBJECT_HEIGHT_M


# ---- layers ----------------------------------------------------------------------------------


@dataclass
class TopdownLayers:
    """Bool layers on `grid` (the map plus `pad` cells each side: the scene's grid)."""

    grid: GridSpec
    pad: int
    floor: np.ndarray
    navigable: np.ndarray
    obstacle: np.ndarray
    structure: np.ndarray  # the obstacle cells that are walls; the rest is furniture
    cat_of: np.ndarray  # int16 index into names, -1 none
    names: list[str]
    start_region: np.ndarray  # the largest navigable piece
    quality: dict = field(default_factory=dict)
    low: np.ndarray | None = None  # obstacle cells in the gap of an object short of the floor (OBJECT_GAP_M)

    def labels(self, palette) -> tuple[np.ndarray, dict[str, str], dict[str, int]]:
        """The map's label grid in `palette` on the map's own cells (padding removed), the
        categories spelled differently there, and {category the palette lacks: cells} (obstacle)."""
        out = np.full(self.grid.shape, UNKNOWN, np.int16)
        out[self.floor] = FREE
        out[self.obstacle] = OBSTACLE
        lut, renamed, missing = category_labels(self.names, palette)
        has = self.cat_of >= 0
        out[has] = np.asarray(lut + [OBSTACLE], np.int16)[self.cat_of[has]]
        counts = np.bincount(self.cat_of[has], minlength=len(self.names))
        unmapped = {}
        for k, name in enumerate(self.names):
            if name in missing and counts[k]:
                unmapped[name] = unmapped.get(name, 0) + int(counts[k])
        p = self.pad
        return out[p:-p, p:-p], renamed, unmapped


def _padded(grid: GridSpec, pad: int) -> GridSpec:
    res = grid.metres_per_pixel
    return GridSpec(grid.height + 2 * pad, grid.width + 2 * pad, res,
                    round(grid.origin_x - pad * res, 6), round(grid.origin_y - pad * res, 6))


def _pad_cells(res: float) -> int:
    # room for the footprint closing and the wall band, so neither touches the array's edge
    return math.ceil((FOOTPRINT_CLOSING_M + WALL_BAND_M) / res) + 2


def layers_from_onehot(nav0: np.ndarray, wall0: np.ndarray, cat_of: np.ndarray, names: list[str], grid: GridSpec, *,
                       eroded_m: float = 0.0, agent_radius_m: float = AgentSpec().radius_m,
                       source: str = "map", check: bool = True) -> TopdownLayers:
    """Layers from a one-hot top-down map's navigable, wall and category (index, -1 none) arrays."""
    res = grid.metres_per_pixel
    pad = _pad_cells(res)
    nav0, wall, cat_of = (np.pad(a, pad, constant_values=v) for a, v in ((nav0, False), (wall0, False), (cat_of, -1)))
    cat = cat_of >= 0
    blocked = cat | wall
    nav = ndimage.binary_closing(nav0, SPECKLE_CLOSING) & ~blocked
    filled = int((nav & ~nav0).sum())
    if eroded_m > 0:
        floor = _dilate(nav, round(eroded_m / res)) & ~blocked
        navigable = nav
    else:
        floor, navigable = nav, None
    known = floor | blocked
    r = FOOTPRINT_CLOSING_M / res
    footprint = _footprint(known, r)
    band = _dilate(footprint, WALL_BAND_M / res) & ~footprint
    obstacle = (footprint | band) & ~floor & ~cat
    gap = _object_gaps(footprint & ~floor & ~blocked, floor, wall, cat_of, len(names), r, OBJECT_GAP_M / res)
    structure = _touching(obstacle & ~gap, band)
    border = _border_share(nav0[pad:-pad, pad:-pad])
    return _finish(grid, pad, floor, navigable, obstacle, structure, cat_of, names, footprint, agent_radius_m,
                   {"eroded_m": eroded_m, "speckle_filled_m2": round(filled * res * res, 2),
                    "navigable_border_share": round(border, 3),
                    "object_gap_m2": round(float(gap.sum()) * res * res, 2)}, source, check, low=gap)


def _footprint(known: np.ndarray, r: float) -> np.ndarray:
    """`known` closed with a disc of radius r (cells), holes filled."""
    return ndimage.binary_fill_holes(_erode(_dilate(known, r), r)) | known


def _object_gaps(unlabelled: np.ndarray, floor: np.ndarray, wall: np.ndarray, cat_of: np.ndarray, n_names: int,
                 closing: float, r: float) -> np.ndarray:
    """The `unlabelled` cells on a short way (distance to floor + to object <= r + 1 cell) from
    the floor to an object blob (8-connected, one category) that no floor cell touches, outside
    the footprint floor and walls alone close (radius `closing`): where the outline would run
    without the objects. A wall between two floors lies inside it and is never a gap."""
    near_floor = ndimage.binary_dilation(floor, np.ones((3, 3), bool))
    cut_off = np.zeros(floor.shape, bool)
    for k in range(n_names):
        blob = cat_of == k
        if not blob.any():
            continue
        lab, n = ndimage.label(blob, structure=np.ones((3, 3)))
        touched = np.zeros(n + 1, bool)
        touched[np.unique(lab[near_floor & blob])] = True
        cut_off |= (lab > 0) & ~touched[lab]
    if not cut_off.any() or not floor.any():
        return np.zeros(floor.shape, bool)
    d_floor = ndimage.distance_transform_edt(~floor)
    d_object = ndimage.distance_transform_edt(~cut_off)
    near = unlabelled & (d_floor + d_object <= r + 1 + 1e-6)
    return near & ~_footprint(floor | wall, closing) if near.any() else near


def layers_from_labels(labels: np.ndarray, palette, grid: GridSpec, *, agent_radius_m: float = AgentSpec().radius_m,
                       source: str = "map", check: bool = True) -> TopdownLayers:
    """Layers from a label grid: free = floor, obstacle = obstacles as drawn, categories = objects."""
    pad = _pad_cells(grid.metres_per_pixel)
    labels = np.pad(labels, pad, constant_values=UNKNOWN)
    cat_of = np.where(labels >= CATEGORY_BASE, labels - CATEGORY_BASE, -1).astype(np.int16)
    floor, obstacle = labels == FREE, labels == OBSTACLE
    unknown = labels == UNKNOWN
    # a wall is an obstacle piece that reaches the unknown outside; a piece inside the rooms is furniture
    structure = _touching(obstacle, unknown)
    footprint = ndimage.binary_fill_holes(~unknown)
    return _finish(grid, pad, floor, None, obstacle, structure, cat_of, list(palette.categories), footprint,
                   agent_radius_m, {"eroded_m": 0.0}, source, check)


def _touching(mask: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The 8-connected pieces of `mask` that touch a cell of `other`."""
    lab, n = ndimage.label(mask, structure=np.ones((3, 3)))
    if n == 0:
        return np.zeros_like(mask)
    near = ndimage.binary_dilation(other, np.ones((3, 3), bool))
    hit = np.zeros(n + 1, bool)
    hit[np.unique(lab[near & mask])] = True
    hit[0] = False
    return hit[lab]


def _border_share(nav: np.ndarray) -> float:
    edge = np.concatenate([nav[0], nav[-1], nav[1:-1, 0], nav[1:-1, -1]])
    return float(edge.mean()) if edge.size else 0.0


def _finish(grid, pad, floor, navigable, obstacle, structure, cat_of, names, footprint, agent_radius_m, extra,
            source, check, low=None) -> TopdownLayers:
    res = grid.metres_per_pixel
    if navigable is None:
        navigable = floor & (ndimage.distance_transform_edt(floor) * res >= agent_radius_m + res / 2)
    lab, n = ndimage.label(navigable)
    sizes = np.bincount(lab.ravel())[1:]
    start = lab == (int(np.argmax(sizes)) + 1) if n else np.zeros_like(navigable)
    area = float(navigable.sum()) * res * res
    foot = float(footprint.sum()) * res * res
    quality = {
        "navigable_m2": round(area, 2), "footprint_m2": round(foot, 2),
        "navigable_share": round(area / foot, 3) if foot else 0.0, "pieces": int(n),
        "piece_m2": [round(float(s) * res * res, 2) for s in sorted(sizes, reverse=True)[:5]],
        "start_piece_m2": round(float(start.sum()) * res * res, 2), **extra,
    }
    layers = TopdownLayers(_padded(grid, pad), pad, floor, navigable, obstacle, structure & obstacle,
                           cat_of.astype(np.int16), list(names), start, quality,
                           None if low is None else low & obstacle & ~structure)
    if check:
        check_quality(quality, source)
    return layers


def check_quality(q: dict, source: str) -> None:
    """Refuse a scene whose navigable area is implausible against its map, in one sentence."""
    fix = ("check that the navigable channel is the layout's first (pass --layout, or a JSON layout, when "
           "the channels are in another order) and that the cell size is right")
    if q.get("navigable_border_share", 0.0) > MAX_BORDER_SHARE:
        raise PlmdError(f"{source}: the navigable layer covers {q['navigable_border_share']:.0%} of the map's border, "
                        f"so it looks like out-of-bounds rather than floor; {fix}.")
    if q["navigable_m2"] <= 0 or q["navigable_share"] < MIN_NAVIGABLE_SHARE:
        raise PlmdError(f"{source}: only {q['navigable_m2']:.2f} m2 of its {q['footprint_m2']:.1f} m2 footprint is "
                        f"navigable ({q['navigable_share']:.1%}, under {MIN_NAVIGABLE_SHARE:.0%}); {fix}.")


def _onehot_parts(la: LayoutArray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    v = la.array > 0.5
    lay = la.layout
    nav = v[lay.index(NAVIGABLE)[0]]
    wall = np.zeros(nav.shape, bool)
    for ch in lay.index(WALL) + lay.index(OBSTACLE_ROLE):
        wall |= v[ch]
    cats = lay.categories()
    cat_of = np.full(nav.shape, -1, np.int16)
    for k, (ch, _) in enumerate(cats):  # the last category channel wins where several overlap
        cat_of[v[ch]] = k
    return nav, wall & (cat_of < 0), cat_of, [name for _, name in cats]


def resolve_scale(la: LayoutArray, fallback: float | None) -> tuple[float | None, str]:
    """The file's own cell size, else `fallback` (a --metres-per-pixel), else the layout's."""
    if la.scale_source == "file":
        return la.metres_per_pixel, "file"
    if fallback is not None:
        return float(fallback), "argument"
    return la.metres_per_pixel, la.scale_source


def layers_from_array(la: LayoutArray, palette, *, metres_per_pixel: float | None = None,
                      agent_radius_m: float = AgentSpec().radius_m, check: bool = True) -> TopdownLayers:
    """Layers of a map array in any layout; `check` refuses implausible scenes (see check_quality)."""
    mpp, _ = resolve_scale(la, metres_per_pixel)
    if mpp is None and la.layout.kind == "partial":
        mpp = IMAGE_METRES_PER_PIXEL  # a mapper's state, like a label-map image, is in plmd's 5 cm cells
    if mpp is None:
        if check:
            raise PlmdError(f"{la.path} states no cell size (layout '{la.layout.name}' has no metres_per_pixel and the "
                            "file no `metres_per_pixel`); pass --metres-per-pixel or add it to the layout JSON.")
        mpp = IMAGE_METRES_PER_PIXEL  # label grids only: the rules need some cell size
    _, h, w = la.array.shape
    grid = GridSpec(h, w, mpp, la.origin[0], la.origin[1])
    if la.layout.kind == "partial":
        return layers_from_labels(partial_to_labels(la.array, la.layout, palette), palette, grid,
                                  agent_radius_m=agent_radius_m, source=str(la.path), check=check)
    nav, wall, cat_of, names = _onehot_parts(la)
    return layers_from_onehot(nav, wall, cat_of, names, grid, eroded_m=la.layout.navigable_eroded_m,
                              agent_radius_m=agent_radius_m, source=str(la.path), check=check)


# ---- reading any map file as a label grid ------------------------------------------------------


@dataclass(frozen=True)
class MapLabels:
    """A map file as a label grid, with what the file says about itself."""

    labels: np.ndarray
    layout: str | None  # None: an image
    metres_per_pixel: float | None  # None: the file and its layout state none
    scale_source: str  # file | layout | none
    origin: tuple[float, float]
    renamed: dict[str, str]  # layout category -> palette category, where spelled differently
    unmapped: dict[str, int]  # categories the palette lacks -> cells, drawn as obstacle
    quality: dict | None = None  # top-down maps: the layer report

    def to_dict(self) -> dict:
        return {"layout": self.layout, "metres_per_pixel": self.metres_per_pixel, "scale_source": self.scale_source,
                "origin": list(self.origin), "renamed_categories": self.renamed, "unmapped_categories": self.unmapped,
                **({"map_quality": self.quality} if self.quality is not None else {})}


def read_map_labels(path, palette, layout: str | Layout | None = None, snap: bool = False) -> MapLabels:
    """Any map file -> label grid in `palette`: a label-map image, or a .npy/.npz array in any
    layout (`layout`, else the one the file names or its channel count gives)."""
    path = Path(path)
    if path.suffix.lower() not in TENSOR_SUFFIXES:
        return MapLabels(read_label_map(path, palette, snap=snap), None, None, "none", (0.0, 0.0), {}, {})
    la = read_layout_array(path, palette, layout)
    if la.layout.kind == "partial":
        names = [name for _, name in la.layout.categories()]
        _, renamed, missing = category_labels(names, palette)
        unmapped = {name: int((la.array[ch] > 0.5).sum()) for ch, name in la.layout.categories() if name in missing}
        labels = partial_to_labels(la.array, la.layout, palette)
        return MapLabels(labels, la.layout.name, la.metres_per_pixel, la.scale_source, la.origin, renamed,
                         {k: v for k, v in unmapped.items() if v})
    layers = layers_from_array(la, palette, check=False)
    labels, renamed, unmapped = layers.labels(palette)
    return MapLabels(labels, la.layout.name, la.metres_per_pixel, la.scale_source, la.origin, renamed, unmapped,
                     layers.quality)
