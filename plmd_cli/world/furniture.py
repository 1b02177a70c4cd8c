"""Furniture kinds: real sizes, palette categories and simple part geometry.

Sizes (width along the object's local x, depth along local y, height) are the medians of the
bounding boxes of AI2's ProcTHOR asset database (`procthor/databases/asset-database.json` in the
`procthor` PyPI package, ~1,600 real assets), read once and copied here as data:
Chair 0.48x0.54x0.88, Sofa 2.40x0.93x0.92 (we use 2.0 m, a typical three-seater), ArmChair
0.94x0.89x0.88, HousePlant 0.36x0.39x0.65, Bed 1.37x2.24x0.91, Toilet 0.53x0.92x0.99 (depth
incl. tank; we use 0.70), Television 1.14x0.31x0.81 (incl. its foot; the screen alone is about
1.1x0.08x0.65), DiningTable 1.47x0.96x0.76, Fridge 1.00x0.72x1.84 (we use 0.80 wide),
Dresser 1.20x0.51x0.97, Desk 1.39x0.62x0.79, CounterTop depth 0.61 height 0.94,
ShelvingUnit 0.91x0.34x1.44, TVStand 1.20x0.60x0.71, SideTable 0.62x0.39x0.66,
CoffeeTable 1.13x0.66x0.44, Book 0.22x0.27x0.03, AlarmClock 0.19x0.09x0.18, Vase 0.18x0.17x0.21,
Cup 0.11x0.11x0.15, Bottle 0.11x0.11x0.25.
ProcTHOR has no oven or bathtub asset; those use standard appliance/fixture sizes: a 30-inch
range 0.76x0.65x0.92 and a 60x30-inch alcove bathtub 1.52x0.76x0.55.
The unlabelled pieces that only the clutter option places (wardrobe, side table, storage box,
ottoman, shoe rack, floor lamp) use common retail sizes; none has a palette category, as most of
what stands in a real house has none in a 15-category map.
"""

from __future__ import annotations

from dataclasses import dataclass

Box = tuple[float, float, float, float, float, float]  # x0, y0, z0, x1, y1, z1 in the local frame


@dataclass(frozen=True)
class Kind:
    name: str
    size: tuple[float, float, float]  # width (local x), depth (local y), height
    category: str | None  # palette category name, None = uncategorised obstacle
    shape: str = "box"  # which part builder draws it
    surface: bool = False  # small objects may stand on top
    goal: bool = False  # an ObjectNav goal category (needs a view point)


KINDS: dict[str, Kind] = {
    k.name: k
    for k in [
        Kind("chair", (0.48, 0.54, 0.88), "chair", "chair", goal=True),
        Kind("armchair", (0.90, 0.85, 0.88), "chair", "sofa", goal=True),
        Kind("sofa", (2.00, 0.93, 0.85), "couch", "sofa", goal=True),
        Kind("potted_plant", (0.40, 0.40, 0.80), "potted plant", "plant", goal=True),
        Kind("double_bed", (1.60, 2.10, 0.60), "bed", "bed", goal=True),
        Kind("single_bed", (1.00, 2.00, 0.60), "bed", "bed", goal=True),
        Kind("toilet", (0.45, 0.70, 0.78), "toilet", "toilet", goal=True),
        Kind("tv", (1.10, 0.08, 0.65), "tv", goal=True),
        Kind("dining_table", (1.47, 0.96, 0.76), "dining-table", "table", surface=True),
        Kind("oven", (0.76, 0.65, 0.92), "oven"),
        Kind("kitchen_sink", (0.80, 0.60, 0.92), "sink", surface=True),
        Kind("bathroom_sink", (0.60, 0.46, 0.85), "sink", surface=True),
        Kind("refrigerator", (0.80, 0.72, 1.84), "refrigerator"),
        Kind("counter", (0.80, 0.61, 0.92), None, surface=True),
        Kind("tv_stand", (1.20, 0.45, 0.50), None, surface=True),
        Kind("coffee_table", (1.13, 0.66, 0.44), None, "table", surface=True),
        Kind("nightstand", (0.50, 0.40, 0.60), None, surface=True),
        Kind("dresser", (1.20, 0.51, 0.97), None, surface=True),
        Kind("desk", (1.39, 0.62, 0.76), None, "table", surface=True),
        Kind("shelf", (0.91, 0.34, 1.44), None, surface=True),
        Kind("sideboard", (1.40, 0.45, 0.85), None, surface=True),
        Kind("cabinet", (0.80, 0.45, 0.90), None, surface=True),
        Kind("bathtub", (1.52, 0.76, 0.55), None, "bathtub"),
        Kind("wardrobe", (1.00, 0.60, 2.00), None),
        Kind("side_table", (0.50, 0.40, 0.60), None, "table", surface=True),
        Kind("storage_box", (0.50, 0.40, 0.40), None),
        Kind("ottoman", (0.60, 0.60, 0.42), None),
        Kind("shoe_rack", (0.80, 0.30, 0.50), None, surface=True),
        Kind("floor_lamp", (0.30, 0.30, 1.60), None),
        Kind("book", (0.22, 0.27, 0.04), "book"),
        Kind("clock", (0.19, 0.09, 0.18), "clock"),
        Kind("vase", (0.18, 0.17, 0.25), "vase"),
        Kind("cup", (0.10, 0.10, 0.12), "cup"),
        Kind("bottle", (0.09, 0.09, 0.26), "bottle"),
    ]
}

# Which small objects stand on which surface (weights), by how homes are usually dressed.
SURFACE_DRESSING: dict[str, dict[str, float]] = {
    "dining_table": {"vase": 2, "cup": 2, "bottle": 1},
    "coffee_table": {"book": 2, "vase": 1, "cup": 2},
    "counter": {"cup": 2, "bottle": 2, "vase": 0.5},
    "kitchen_sink": {"bottle": 1},
    "bathroom_sink": {"bottle": 1, "cup": 1},
    "tv_stand": {"vase": 1, "clock": 1, "book": 1},
    "nightstand": {"clock": 2, "book": 2, "cup": 1},
    "dresser": {"vase": 1, "clock": 1, "book": 1, "bottle": 1},
    "desk": {"book": 2, "cup": 1, "clock": 1, "bottle": 1},
    "shelf": {"book": 4, "vase": 1, "clock": 1},
    "sideboard": {"vase": 2, "clock": 1, "book": 1},
    "cabinet": {"vase": 1, "book": 1, "clock": 1},
    "side_table": {"book": 2, "cup": 2, "vase": 1, "clock": 1},
    "shoe_rack": {"bottle": 1, "vase": 1},
}
SURFACE_COUNT = {"counter": (1, 3), "shelf": (1, 3), "dining_table": (1, 3), "coffee_table": (1, 3)}


def parts(shape: str, w: float, d: float, h: float) -> list[Box]:
    """Boxes making up one object, local frame: centred on the footprint, front = +y, z from 0."""
    x0, x1, y0, y1 = -w / 2, w / 2, -d / 2, d / 2
    if shape == "table":
        top, leg, inset = 0.04, 0.06, 0.03
        boxes: list[Box] = [(x0, y0, h - top, x1, y1, h)]
        for lx in (x0 + inset, x1 - inset - leg):
            for ly in (y0 + inset, y1 - inset - leg):
                boxes.append((lx, ly, 0.0, lx + leg, ly + leg, h - top))
        return boxes
    if shape == "chair":
        seat, leg = 0.45, 0.04
        boxes = [(x0, y0, seat - 0.05, x1, y1, seat), (x0, y0, seat, x1, y0 + 0.06, h)]
        for lx in (x0, x1 - leg):
            for ly in (y0, y1 - leg):
                boxes.append((lx, ly, 0.0, lx + leg, ly + leg, seat - 0.05))
        return boxes
    if shape == "sofa":
        arm = min(0.18, w * 0.15)
        return [
            (x0 + arm, y0, 0.0, x1 - arm, y1, 0.42),
            (x0 + arm, y0, 0.42, x1 - arm, y0 + 0.22, h),
            (x0, y0, 0.0, x0 + arm, y1, 0.62),
            (x1 - arm, y0, 0.0, x1, y1, 0.62),
        ]
    if shape == "bed":
        return [(x0, y0 + 0.08, 0.0, x1, y1, h), (x0, y0, 0.0, x1, y0 + 0.08, 1.05)]
    if shape == "toilet":
        return [(x0 + 0.04, y0 + 0.2, 0.0, x1 - 0.04, y1, 0.40), (x0, y0, 0.0, x1, y0 + 0.2, h)]
    if shape == "plant":
        pot = min(w, d) * 0.7
        return [(-pot / 2, -pot / 2, 0.0, pot / 2, pot / 2, 0.30), (x0, y0, 0.30, x1, y1, h)]
    if shape == "bathtub":
        rim = 0.07
        return [
            (x0, y0, 0.0, x1, y1, 0.15),
            (x0, y0, 0.15, x1, y0 + rim, h),
            (x0, y1 - rim, 0.15, x1, y1, h),
            (x0, y0 + rim, 0.15, x0 + rim, y1 - rim, h),
            (x1 - rim, y0 + rim, 0.15, x1, y1 - rim, h),
        ]
    return [(x0, y0, 0.0, x1, y1, h)]
