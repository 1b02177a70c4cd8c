"""Furniture placement machinery: occupancy on a 5 cm grid and the moves the room rules use.

`Placer` keeps two masks over the house: `solid` (footprints of floor pieces) and `reserved`
(clearances in front of furniture and the zones around doors, where nothing may stand). The
moves: `against_wall` (back to a wall, with a clearance strip in front), `on_top` (a small object
on a surface), `corner_plant` and `dress` (the surface's typical small objects). Every random
choice comes from the Placer's generator, in call order, so the rules stay deterministic.
"""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.world.furniture import KINDS, SURFACE_COUNT, SURFACE_DRESSING
from plmd_cli.world.house import House, HouseObject, Rect, Room

CELL_M = 0.05  # placement grid


class Placer:
    """Occupancy bookkeeping on a 5 cm grid: `solid` footprints, `reserved` clearances/door zones."""

    def __init__(self, house: House, rng: np.random.Generator):
        bx0, by0, bx1, by1 = house.bounds
        self.ox, self.oy = bx0 - 0.5, by0 - 0.5
        self.h = int(math.ceil((by1 - by0 + 1.0) / CELL_M))
        self.w = int(math.ceil((bx1 - bx0 + 1.0) / CELL_M))
        self.solid = np.zeros((self.h, self.w), bool)
        self.reserved = np.zeros((self.h, self.w), bool)
        self.house, self.rng = house, rng
        self.style = None  # the house's FurnishStyle (plmd_cli.world.furnish), set by furnish_house
        self.next_id = 1
        for d in house.doors:
            half = d.width / 2 + 0.05
            # A wall-wide opening (open plan, a merged room) keeps a narrower walkway free.
            reach = 0.4 if d.height >= house.wall_height - 1e-6 else 0.8
            if d.axis == "x":
                self.mark(self.reserved, (d.x - half, d.y - reach, d.x + half, d.y + reach))
            else:
                self.mark(self.reserved, (d.x - reach, d.y - half, d.x + reach, d.y + half))

    def cells(self, r: Rect):
        """The (row, col) slices of the cells that rectangle `r` covers."""
        c0 = int(math.floor((r[0] - self.ox) / CELL_M + 1e-6))
        c1 = int(math.ceil((r[2] - self.ox) / CELL_M - 1e-6))
        r0 = int(math.floor((r[1] - self.oy) / CELL_M + 1e-6))
        r1 = int(math.ceil((r[3] - self.oy) / CELL_M - 1e-6))
        return slice(max(r0, 0), max(r1, 0)), slice(max(c0, 0), max(c1, 0))

    def mark(self, mask, r: Rect):
        mask[self.cells(r)] = True

    def any_in(self, mask, r: Rect) -> bool:
        return bool(mask[self.cells(r)].any())

    @staticmethod
    def inside(r: Rect, inner: Rect) -> bool:
        return r[0] >= inner[0] - 1e-6 and r[1] >= inner[1] - 1e-6 and r[2] <= inner[2] + 1e-6 and r[3] <= inner[3] + 1e-6

    def fits(self, fp: Rect, clear: list[Rect], inner: Rect) -> bool:
        if not self.inside(fp, inner) or self.any_in(self.solid, fp) or self.any_in(self.reserved, fp):
            return False
        return all(self.inside(c, inner) and not self.any_in(self.solid, c) for c in clear)

    def add(self, objects: list, kind: str, x, y, yaw, room: int, size=None, z=0.0, parent=None, clear=()) -> HouseObject:
        k = KINDS[kind]
        w, d, h = size or k.size
        o = HouseObject(self.next_id, kind, k.category, round(float(x), 4), round(float(y), 4), round(float(yaw), 6) + 0.0,
                        round(w, 4), round(d, 4), round(h, 4), round(z, 4), room, parent)
        self.next_id += 1
        objects.append(o)
        if parent is None:
            self.mark(self.solid, o.footprint())
            for c in clear:
                self.mark(self.reserved, c)
        return o


SIDES = ("S", "N", "W", "E")
_YAW = {"S": 0.0, "N": math.pi, "W": -math.pi / 2, "E": math.pi / 2}


def wall_pose(inner: Rect, side: str, w: float, d: float, t: float, gap: float = 0.0):
    """Object with its back to `side` of `inner`, at fraction t along the wall: (x, y, yaw, footprint)."""
    x0, y0, x1, y1 = inner
    if side in ("S", "N"):
        x = x0 + w / 2 + t * max(0.0, (x1 - x0) - w)
        y = y0 + gap + d / 2 if side == "S" else y1 - gap - d / 2
        fp = (x - w / 2, y - d / 2, x + w / 2, y + d / 2)
    else:
        y = y0 + w / 2 + t * max(0.0, (y1 - y0) - w)
        x = x0 + gap + d / 2 if side == "W" else x1 - gap - d / 2
        fp = (x - d / 2, y - w / 2, x + d / 2, y + w / 2)
    x, y = round(x, 4), round(y, 4)
    hw = (fp[2] - fp[0]) / 2
    hd = (fp[3] - fp[1]) / 2
    fp = (x - hw, y - hd, x + hw, y + hd)
    return x, y, _YAW[side], fp


def front_strip(fp: Rect, side: str, depth: float, extra_w: float = 0.0) -> Rect:
    """Clearance strip of `depth` in front of an object whose back is on `side`."""
    x0, y0, x1, y1 = fp
    if side == "S":
        return (x0 - extra_w, y1, x1 + extra_w, y1 + depth)
    if side == "N":
        return (x0 - extra_w, y0 - depth, x1 + extra_w, y0)
    if side == "W":
        return (x1, y0 - extra_w, x1 + depth, y1 + extra_w)
    return (x0 - depth, y0 - extra_w, x0, y1 + extra_w)


def against_wall(pl: Placer, objs, room: Room, inner: Rect, kind: str, *, sides=SIDES, ts=None, clear=0.6,
             side_clear=0.0, tries=24, size=None, z=0.0):
    """Place `kind` with its back to a wall (its bottom `z` above the floor); returns (object,
    side) or (None, None)."""
    w, d, h = size or KINDS[kind].size
    rng = pl.rng
    for _ in range(tries):
        side = sides[int(rng.integers(len(sides)))]
        t = float(rng.random()) if ts is None else float(ts[int(rng.integers(len(ts)))])
        x, y, yaw, fp = wall_pose(inner, side, w, d, t)
        strips = [front_strip(fp, side, clear, side_clear)] if clear > 0 else []
        if pl.fits(fp, strips, inner):
            return pl.add(objs, kind, x, y, yaw, room.id, size=(w, d, h), clear=strips, z=z), side
    return None, None


def free_standing(pl: Placer, objs, room: Room, inner: Rect, kind: str, *, clear=0.4, tries=12):
    """Place `kind` anywhere in the room at a random axis-aligned yaw, `clear` metres from every
    other piece (floor clutter: a box, an ottoman, a chair pulled out); the object or None."""
    w, d, h = KINDS[kind].size
    x0, y0, x1, y1 = inner
    rng = pl.rng
    for _ in range(tries):
        yaw = float(rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2]))
        hx, hy = (w / 2, d / 2) if abs(math.sin(yaw)) < 0.5 else (d / 2, w / 2)
        if x1 - x0 < 2 * hx or y1 - y0 < 2 * hy:
            return None
        x, y = round(rng.uniform(x0 + hx, x1 - hx), 2), round(rng.uniform(y0 + hy, y1 - hy), 2)
        fp = (x - hx, y - hy, x + hx, y + hy)
        around = (fp[0] - clear, fp[1] - clear, fp[2] + clear, fp[3] + clear)
        if pl.fits(fp, [], inner) and not pl.any_in(pl.solid, around):
            return pl.add(objs, kind, x, y, yaw, room.id, clear=[around])
    return None


def wall_mount(pl: Placer, objs, below: HouseObject, kind: str = "tv"):
    """`kind` hung on the wall behind `below` (a stand or dresser with its back to a wall), its
    bottom 0.3-0.6 m above `below`'s top: a wall-mounted tv, as the projection of a real house
    shows it (against the wall, over the furniture under it)."""
    w, d, h = KINDS[kind].size
    back = -(below.depth / 2 - d / 2)  # local -y is the wall side
    c, s = math.cos(below.yaw), math.sin(below.yaw)
    x, y = below.x - s * back, below.y + c * back
    z = below.z + below.height + float(pl.rng.uniform(0.3, 0.6))
    return pl.add(objs, kind, x, y, below.yaw, below.room, size=(w, d, h), z=z, parent=below.id)


def on_top(pl: Placer, objs, parent: HouseObject, kind: str, at=None):
    """A small object on `parent`'s top; `at` = (dx, dy) in the parent's local frame, else random."""
    w, d, h = KINDS[kind].size
    top = parent.z + parent.height
    rng = pl.rng
    siblings = [o for o in objs if o.parent == parent.id]
    for _ in range(12):
        if at is None:
            lim_x, lim_y = (parent.width - max(w, d)) / 2 - 0.02, (parent.depth - max(w, d)) / 2 - 0.02
            if lim_x < 0 or lim_y < 0:
                return None
            dx, dy = rng.uniform(-lim_x, lim_x), rng.uniform(-lim_y, lim_y)
            yaw = parent.yaw + rng.uniform(-math.pi, math.pi)
        else:
            (dx, dy), yaw = at, parent.yaw
        c, s = math.cos(parent.yaw), math.sin(parent.yaw)
        x, y = parent.x + c * dx - s * dy, parent.y + s * dx + c * dy
        r = max(w, d) / 2 + 0.01
        if all(math.hypot(x - o.x, y - o.y) > r + max(o.width, o.depth) / 2 for o in siblings):
            return pl.add(objs, kind, x, y, yaw, parent.room, size=(w, d, h), z=top, parent=parent.id)
        if at is not None:
            return None
    return None


def corner_plant(pl, objs, room, inner, p=1.0):
    """With probability p, a potted plant in a corner (the ends of a wall)."""
    if pl.rng.random() < p:
        return against_wall(pl, objs, room, inner, "potted_plant", ts=(0.0, 1.0), clear=0.5, tries=12)[0]
    return None


def dress(pl, objs, surface: HouseObject):
    """A random number of the surface's typical small objects (furniture.SURFACE_DRESSING) on it."""
    table = SURFACE_DRESSING.get(surface.kind)
    if not table:
        return
    lo, hi = SURFACE_COUNT.get(surface.kind, (1, 2))
    kinds = sorted(table)
    p = np.array([table[k] for k in kinds], float)
    for _ in range(int(pl.rng.integers(lo, hi + 1))):
        on_top(pl, objs, surface, kinds[int(pl.rng.choice(len(kinds), p=p / p.sum()))])
