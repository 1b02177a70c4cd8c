"""Furnishing: room-type rules place furniture and small objects, then a connectivity check.

`ROOM_RULES` maps a room type to the function that furnishes one room of that type; a type
without a rule is furnished like a hallway. Each rule takes (placer, objects, room, inner), where
`inner` is the room rectangle shrunk by 10 cm (half an interior wall), and appends what it places
to `objects`; the house being furnished is `placer.house`. Rules place the big pieces first and
dress surfaces with small objects as they go (plmd_cli.world.placement has the moves).

A FurnishStyle (the house's style options, plmd_cli.world.layout) adds: wall-mounted tvs, a
lighter rule for annexes (the second rectangle of a merged room, which would otherwise get a
second sofa set or bed), and clutter: extra pieces per room, mostly unlabelled, and more small
objects on the surfaces, in a number that grows with the house's density.

After all rooms, furniture that cuts a room off from the rest (for an agent of AgentSpec's
radius) is removed, one piece at a time, and object ids are renumbered 1..N in placement order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import ndimage

from plmd_cli.world.furniture import KINDS, SURFACE_DRESSING
from plmd_cli.world.house import House, HouseObject, Rect, Room, snap, wall_rect
from plmd_cli.world.placement import (
    CELL_M,
    SIDES,
    Placer,
    against_wall,
    corner_plant,
    dress,
    free_standing,
    front_strip,
    on_top,
    wall_mount,
    wall_pose,
)
from plmd_cli.world.types import AgentSpec

RoomRule = Callable[[Placer, list[HouseObject], Room, Rect], None]


@dataclass
class FurnishStyle:
    """A house's furnishing style. rng: the layout's style generator (decisions only; positions
    come from the Placer's); density: extra pieces per 10 m2 of room (Poisson mean); wall_tv: the
    chance a tv hangs on the wall; annexes: {annex room index: host room index}."""

    rng: np.random.Generator
    density: float = 0.0
    wall_tv: float = 0.0
    annexes: dict[int, int] = field(default_factory=dict)

    def hang_tv(self) -> bool:
        return self.wall_tv > 0 and self.rng.random() < self.wall_tv


def _tv_on(pl, objs, below, at):
    """The tv on `below`'s top, or hung on the wall above it (FurnishStyle.wall_tv)."""
    if pl.style is not None and pl.style.hang_tv():
        return wall_mount(pl, objs, below)
    return on_top(pl, objs, below, "tv", at=at)


# ---------------------------------------------------------------- furniture groups


def _living_set(pl, objs, room, inner):
    """Sofa facing a tv on a stand, coffee table between them, armchair, plants, a shelf."""
    sofa, side = against_wall(pl, objs, room, inner, "sofa", clear=0.0, ts=(0.3, 0.4, 0.5, 0.6, 0.7))
    if sofa is not None:
        # Coffee table 0.45 m in front of the sofa, the tv on a stand on the opposite wall.
        fx, fy = -math.sin(sofa.yaw), math.cos(sofa.yaw)
        off = sofa.depth / 2 + 0.45 + KINDS["coffee_table"].size[1] / 2
        cx, cy = snap(sofa.x + fx * off, 0.05), snap(sofa.y + fy * off, 0.05)
        ct = HouseObject(0, "coffee_table", None, cx, cy, sofa.yaw, *KINDS["coffee_table"].size)
        fp = ct.footprint()
        if pl.fits(fp, [], inner):
            ct = pl.add(objs, "coffee_table", cx, cy, sofa.yaw, room.id, clear=[front_strip(sofa.footprint(), side, 1.6)])
            for k in pl.rng.choice(["book", "vase", "cup"], size=int(pl.rng.integers(1, 3)), replace=False):
                on_top(pl, objs, ct, str(k))
        else:
            pl.mark(pl.reserved, front_strip(sofa.footprint(), side, 0.8))
        opposite = {"S": "N", "N": "S", "W": "E", "E": "W"}[side]
        span = (inner[2] - inner[0] - 1.2) if side in ("S", "N") else (inner[3] - inner[1] - 1.2)
        along = (sofa.x - inner[0] - 0.6) if side in ("S", "N") else (sofa.y - inner[1] - 0.6)
        t = min(max(along / span, 0.0), 1.0) if span > 0 else 0.5
        stand, _ = against_wall(pl, objs, room, inner, "tv_stand", sides=(opposite,), ts=(t, t, max(t - 0.15, 0), min(t + 0.15, 1)), clear=0.9)
        if stand is None:  # a door is in the way: anywhere on the opposite wall, else a side wall
            stand, _ = against_wall(pl, objs, room, inner, "tv_stand", sides=(opposite,), clear=0.9)
        if stand is None:
            sides = tuple(x for x in SIDES if x not in (side, opposite))
            stand, _ = against_wall(pl, objs, room, inner, "tv_stand", sides=sides, clear=0.9)
        if stand is not None:
            _tv_on(pl, objs, stand, at=(0.0, -0.1))
            if pl.rng.random() < 0.5:
                on_top(pl, objs, stand, str(pl.rng.choice(["vase", "clock"])), at=(0.5, 0.05))
        elif pl.style is not None and pl.style.hang_tv():  # no stand fits: the tv alone on a wall
            against_wall(pl, objs, room, inner, "tv", sides=(opposite,) + tuple(x for x in SIDES if x not in (side, opposite)),
                         clear=1.5, z=round(float(pl.style.rng.uniform(1.0, 1.4)), 2))
    against_wall(pl, objs, room, inner, "armchair", clear=0.7)
    corner_plant(pl, objs, room, inner)
    corner_plant(pl, objs, room, inner, p=0.5)
    shelf, _ = against_wall(pl, objs, room, inner, "shelf", clear=0.7)
    if shelf is not None:
        dress(pl, objs, shelf)


def _kitchen_set(pl, objs, room, inner, eat_in: bool):
    """Appliances and counters along two perpendicular walls; a small table set when eat_in."""
    x0, y0, x1, y1 = inner
    sides = sorted(SIDES, key=lambda s: -((x1 - x0) if s in ("S", "N") else (y1 - y0)))
    order = [sides[int(pl.rng.integers(2))]]
    perp = [s for s in SIDES if (s in ("S", "N")) != (order[0] in ("S", "N"))]
    order.append(perp[int(pl.rng.integers(2))])
    plan = ["refrigerator", "counter", "kitchen_sink", "counter", "oven", "counter", "counter", "counter"]
    placed = set()
    for run, side in enumerate(order):
        length = (x1 - x0) if side in ("S", "N") else (y1 - y0)
        pos = 0.0
        seq = plan if run == 0 else [k for k in plan if k not in placed] + ["counter"] * 3
        for kind in seq:
            if kind in placed and kind != "counter":
                continue
            w, d, h = KINDS[kind].size
            while pos + w <= length + 1e-6:
                x, y, yaw, fp = wall_pose(inner, side, w, d, pos / max(length - w, 1e-6) if length > w else 0.0)
                strip = front_strip(fp, side, 0.9)
                if pl.fits(fp, [strip], inner):
                    o = pl.add(objs, kind, x, y, yaw, room.id, clear=[strip])
                    placed.add(kind)
                    pos += w
                    if kind in SURFACE_DRESSING and pl.rng.random() < 0.7:
                        dress(pl, objs, o)
                    break
                pos += 0.1
    if eat_in:
        _dining_set(pl, objs, room, inner, small=True)
    corner_plant(pl, objs, room, inner, p=0.3)


def _dining_set(pl, objs, room, inner, small=False):
    """A table in the middle of the room with chairs around it; False if it does not fit."""
    x0, y0, x1, y1 = inner
    w, h = x1 - x0, y1 - y0
    long_x = w >= h
    length = min(1.8, (max(w, h) - 2.2)) if not small else min(1.1, max(w, h) - 2.2)
    width = 0.96 if not small else 0.8
    if length < 0.8 or min(w, h) - 2.0 < width:
        return False
    yaw = 0.0 if long_x else math.pi / 2
    for attempt in range(6):
        jitter = 0.0 if attempt == 5 else 0.3
        cx = snap((x0 + x1) / 2 + pl.rng.uniform(-jitter, jitter), 0.05)
        cy = snap((y0 + y1) / 2 + pl.rng.uniform(-jitter, jitter), 0.05)
        probe = HouseObject(0, "dining_table", None, cx, cy, yaw, length, width, 0.76)
        fp = probe.footprint()
        around = (fp[0] - 0.8, fp[1] - 0.8, fp[2] + 0.8, fp[3] + 0.8)
        if pl.fits(fp, [around], inner):
            break
    else:
        return False
    table = pl.add(objs, "dining_table", cx, cy, yaw, room.id, size=(length, width, 0.76))
    n_side = max(1, int(length // 0.6))
    cw, cd, ch = KINDS["chair"].size
    c, s = math.cos(yaw), math.sin(yaw)
    seats = []
    for k in range(n_side):
        u = -length / 2 + (k + 0.5) * length / n_side
        for sgn in (-1, 1):
            seats.append((u, sgn * (width / 2 + cd / 2 - 0.08), yaw + (0 if sgn < 0 else math.pi)))
    if length >= 1.4:
        for sgn in (-1, 1):
            seats.append((sgn * (length / 2 + cd / 2 - 0.08), 0.0, yaw + (-math.pi / 2 if sgn < 0 else math.pi / 2)))
    for u, v, cyaw in seats:
        x, y = cx + c * u - s * v, cy + s * u + c * v
        chair = pl.add(objs, "chair", snap(x, 0.01), snap(y, 0.01), math.atan2(math.sin(cyaw), math.cos(cyaw)), room.id)
        del chair
    pl.mark(pl.reserved, around)
    dress(pl, objs, table)
    return True


def _desk_set(pl, objs, room, inner):
    """A desk against a wall with its chair."""
    desk, side = against_wall(pl, objs, room, inner, "desk", clear=1.0)
    if desk is None:
        return
    fx, fy = -math.sin(desk.yaw), math.cos(desk.yaw)
    off = desk.depth / 2 + KINDS["chair"].size[1] / 2 - 0.1
    # The chair faces the desk: its front (+y local) points back at the desk.
    pl.add(objs, "chair", snap(desk.x + fx * off, 0.01), snap(desk.y + fy * off, 0.01),
           math.atan2(math.sin(desk.yaw + math.pi), math.cos(desk.yaw + math.pi)), room.id)
    dress(pl, objs, desk)


# ---------------------------------------------------------------- rules by room type


def _furnish_living_room(pl, objs, room, inner):
    _living_set(pl, objs, room, inner)
    if len(pl.house.rooms) <= 2:  # a house this small has no kitchen: the living room gets one
        _kitchen_set(pl, objs, room, inner, eat_in=False)


def _furnish_kitchen(pl, objs, room, inner):
    has_dining = any(r.type == "dining room" for r in pl.house.rooms)
    _kitchen_set(pl, objs, room, inner, eat_in=not has_dining and room.area > 12)


def _furnish_dining(pl, objs, room, inner):
    if not _dining_set(pl, objs, room, inner):
        _dining_set(pl, objs, room, inner, small=True)
    sb, _ = against_wall(pl, objs, room, inner, "sideboard", clear=0.7)
    if sb is not None:
        dress(pl, objs, sb)
    corner_plant(pl, objs, room, inner, p=0.7)


def _furnish_bedroom(pl, objs, room, inner):
    x0, y0, x1, y1 = inner
    kind = "double_bed" if min(x1 - x0, y1 - y0) >= 3.0 else "single_bed"
    bw, bd, bh = KINDS[kind].size
    ns_w = KINDS["nightstand"].size[0]
    for _ in range(16):
        side = SIDES[int(pl.rng.integers(4))]
        t = float(pl.rng.uniform(0.2, 0.8))
        x, y, yaw, fp = wall_pose(inner, side, bw + 2 * ns_w, bd, t)
        bx, by = x, y
        bed = HouseObject(0, kind, None, bx, by, yaw, bw, bd, bh)
        bfp = bed.footprint()
        clear = [front_strip(bfp, side, 0.7, 0.6)]
        if pl.fits(bfp, clear, inner):
            bed = pl.add(objs, kind, bx, by, yaw, room.id, clear=clear)
            c, s = math.cos(yaw), math.sin(yaw)
            for sgn in (-1, 1):
                u = sgn * (bw / 2 + ns_w / 2 + 0.02)
                v = -bd / 2 + KINDS["nightstand"].size[1] / 2
                nx, ny = bx + c * u - s * v, by + s * u + c * v
                ns = HouseObject(0, "nightstand", None, nx, ny, yaw, *KINDS["nightstand"].size)
                if pl.fits(ns.footprint(), [], inner):
                    ns = pl.add(objs, "nightstand", snap(nx, 0.01), snap(ny, 0.01), yaw, room.id)
                    if pl.rng.random() < 0.8:
                        dress(pl, objs, ns)
            break
    dresser, _ = against_wall(pl, objs, room, inner, "dresser", clear=0.7)
    if dresser is not None:
        if pl.rng.random() < 0.3:
            _tv_on(pl, objs, dresser, at=(0.0, 0.0))
        else:
            dress(pl, objs, dresser)
    if (x1 - x0) * (y1 - y0) > 13 and pl.rng.random() < 0.5:
        _desk_set(pl, objs, room, inner)
    corner_plant(pl, objs, room, inner, p=0.5)


def _furnish_bathroom(pl, objs, room, inner):
    against_wall(pl, objs, room, inner, "bathtub", clear=0.6, ts=(0.0, 1.0), tries=12)
    against_wall(pl, objs, room, inner, "toilet", clear=0.6, side_clear=0.1)
    sink, _ = against_wall(pl, objs, room, inner, "bathroom_sink", clear=0.6)
    if sink is not None and pl.rng.random() < 0.7:
        dress(pl, objs, sink)
    corner_plant(pl, objs, room, inner, p=0.2)


def _furnish_office(pl, objs, room, inner):
    _desk_set(pl, objs, room, inner)
    shelf, _ = against_wall(pl, objs, room, inner, "shelf", clear=0.7)
    if shelf is not None:
        dress(pl, objs, shelf)
    cab, _ = against_wall(pl, objs, room, inner, "cabinet", clear=0.7)
    if cab is not None and pl.rng.random() < 0.6:
        dress(pl, objs, cab)
    corner_plant(pl, objs, room, inner, p=0.6)


def _furnish_hallway(pl, objs, room, inner):
    if pl.rng.random() < 0.6:
        cab, _ = against_wall(pl, objs, room, inner, "cabinet", clear=1.0)
        if cab is not None:
            dress(pl, objs, cab)
    corner_plant(pl, objs, room, inner, p=0.5)


ROOM_RULES: dict[str, RoomRule] = {
    "living room": _furnish_living_room,
    "kitchen": _furnish_kitchen,
    "dining room": _furnish_dining,
    "bedroom": _furnish_bedroom,
    "bathroom": _furnish_bathroom,
    "office": _furnish_office,
    "hallway": _furnish_hallway,
}
DEFAULT_RULE: RoomRule = _furnish_hallway


# ---------------------------------------------------------------- style: annexes and clutter


def _furnish_annex(pl, objs, room, inner):
    """The second rectangle of a merged room: what such an alcove holds, not a second room set."""
    if room.type == "living room":
        against_wall(pl, objs, room, inner, "armchair", clear=0.7)
        table, _ = against_wall(pl, objs, room, inner, "side_table", clear=0.5)
        if table is not None:
            dress(pl, objs, table)
    elif room.type == "bedroom":
        against_wall(pl, objs, room, inner, "wardrobe", clear=0.8)
        if pl.rng.random() < 0.5:
            _desk_set(pl, objs, room, inner)
    elif room.type == "kitchen":
        _dining_set(pl, objs, room, inner, small=True)
    else:
        shelf, _ = against_wall(pl, objs, room, inner, "shelf" if room.type == "office" else "sideboard", clear=0.7)
        if shelf is not None:
            dress(pl, objs, shelf)
    corner_plant(pl, objs, room, inner, p=0.5)


# Extra pieces by room type (weights); the free-standing kinds may stand anywhere in the room.
CLUTTER: dict[str, dict[str, float]] = {
    "living room": {"side_table": 2, "ottoman": 1, "storage_box": 1, "floor_lamp": 1, "potted_plant": 1, "shelf": 1, "armchair": 0.5},
    "bedroom": {"wardrobe": 2, "storage_box": 2, "chair": 1, "side_table": 1, "floor_lamp": 0.5},
    "kitchen": {"storage_box": 1, "chair": 1, "cabinet": 1},
    "dining room": {"chair": 1, "cabinet": 1, "potted_plant": 1, "floor_lamp": 0.5},
    "office": {"shelf": 2, "storage_box": 2, "cabinet": 1, "chair": 1, "floor_lamp": 0.5},
    "hallway": {"shoe_rack": 2, "cabinet": 1, "potted_plant": 1, "storage_box": 0.5},
    "bathroom": {"storage_box": 1, "cabinet": 0.5},
}
FREE_STANDING = {"storage_box", "ottoman", "chair", "potted_plant", "floor_lamp", "side_table"}


def _clutter(pl, objs, room, inner, density: float):
    """Poisson(density x area / 10 m2) extra pieces, and a second dressing of surfaces."""
    style = pl.style
    table = CLUTTER.get(room.type, CLUTTER["hallway"])
    kinds = sorted(table)
    weights = np.array([table[k] for k in kinds], float)
    for _ in range(int(style.rng.poisson(density * room.area / 10.0))):
        kind = str(style.rng.choice(kinds, p=weights / weights.sum()))
        if kind in FREE_STANDING and style.rng.random() < 0.5:
            o = free_standing(pl, objs, room, inner, kind)
        else:
            o, _ = against_wall(pl, objs, room, inner, kind, clear=0.6, tries=12)
        if o is not None and KINDS[kind].surface and style.rng.random() < 0.6:
            dress(pl, objs, o)
    for o in [o for o in objs if o.room == room.id and o.parent is None and o.kind in SURFACE_DRESSING]:
        if style.rng.random() < min(1.0, density / 3.0):
            dress(pl, objs, o)


def furnish_house(house: House, rng: np.random.Generator, style: FurnishStyle | None = None) -> list[HouseObject]:
    """Furniture and small objects for every room of `house`, drawn from `rng`; `style` adds
    what the house's style options ask for (None: the rules alone, as every default house)."""
    pl = Placer(house, rng)
    pl.style = style
    objs: list[HouseObject] = []
    for k, room in enumerate(house.rooms):
        x0, y0, x1, y1 = room.rect
        inner = (x0 + 0.1, y0 + 0.1, x1 - 0.1, y1 - 0.1)
        rule = _furnish_annex if style is not None and k in style.annexes else ROOM_RULES.get(room.type, DEFAULT_RULE)
        rule(pl, objs, room, inner)
        if style is not None and style.density > 0:
            _clutter(pl, objs, room, inner, style.density)
    # While a room is cut off, remove the floor piece (in a cut-off room or a room next to it
    # through a door) whose removal reconnects the most rooms; ties go to the latest placed.
    bad = _disconnected_rooms(house, objs, pl)
    for _ in range(40):
        if not bad:
            break
        ids = {house.rooms[i].id for i in bad}
        for d in house.doors:
            if d.rooms[0] in ids or d.rooms[1] in ids:
                ids.update(d.rooms)
        cands = [o for o in objs if o.parent is None and o.room in ids]
        if not cands:
            break
        best = None
        for victim in reversed(cands):
            rest = [o for o in objs if o.id != victim.id and o.parent != victim.id]
            left = _disconnected_rooms(house, rest, pl)
            if best is None or len(left) < len(best[1]):
                best = (rest, left)
            if not left:
                break
        objs, bad = best
    # Renumber so ids are dense 1..N in placement order.
    remap = {o.id: i + 1 for i, o in enumerate(objs)}
    for o in objs:
        o.id = remap[o.id]
        if o.parent is not None:
            o.parent = remap[o.parent]
    return objs


# ---------------------------------------------------------------- connectivity


def _free_components(house: House, objects: list[HouseObject], pl: Placer, radius: float):
    inside = np.zeros_like(pl.solid)
    room_cells = []
    for r in house.rooms:
        m = np.zeros_like(inside)
        m[pl.cells(r.rect)] = True
        room_cells.append(m)
        inside |= m
    blocked = ~inside
    for wl in house.walls:
        pl.mark(blocked, wall_rect(wl))
    for o in objects:
        if o.parent is None:
            pl.mark(blocked, o.footprint())
    clearance = ndimage.distance_transform_edt(~blocked) * CELL_M
    free = clearance >= radius + CELL_M / 2
    lab, n = ndimage.label(free)
    return lab, n, room_cells


def _disconnected_rooms(house, objects, pl, radius=AgentSpec().radius_m) -> list[int]:
    """Indices of the rooms the largest free component (for an agent of `radius`) misses."""
    lab, n, room_cells = _free_components(house, objects, pl, radius)
    if n == 0:
        return list(range(len(house.rooms)))
    main = int(np.argmax(np.bincount(lab.ravel())[1:])) + 1
    return [i for i, m in enumerate(room_cells) if not (lab[m] == main).any()]
