"""Furnishing: room-type rules place furniture and small objects, then a connectivity check.

`ROOM_RULES` maps a room type to the function that furnishes one room of that type; a type
without a rule is furnished like a hallway. Each rule takes (placer, objects, room, inner), where
`inner` is the room rectangle shrunk by 10 cm (half an interior wall), and appends what it places
to `objects`; the house being furnished is `placer.house`. Rules place the big pieces first and
dress surfaces with small objects as they go (plmd_cli.world.placement has the moves).

After all rooms, furniture that cuts a room off from the rest (for an agent of AgentSpec's
radius) is removed, one piece at a time, and object ids are renumbered 1..N in placement order.
"""

from __future__ import annotations

import math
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
    front_strip,
    on_top,
    wall_pose,
)
from plmd_cli.world.types import AgentSpec

RoomRule = Callable[[Placer, list[HouseObject], Room, Rect], None]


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
            on_top(pl, objs, stand, "tv", at=(0.0, -0.1))
            if pl.rng.random() < 0.5:
                on_top(pl, objs, stand, str(pl.rng.choice(["vase", "clock"])), at=(0.5, 0.05))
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
            on_top(pl, objs, dresser, "tv", at=(0.0, 0.0))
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


def furnish_house(house: House, rng: np.random.Generator) -> list[HouseObject]:
    """Furniture and small objects for every room of `house`, drawn from `rng`."""
    pl = Placer(house, rng)
    objs: list[HouseObject] = []
    for room in house.rooms:
        x0, y0, x1, y1 = room.rect
        inner = (x0 + 0.1, y0 + 0.1, x1 - 0.1, y1 - 0.1)
        ROOM_RULES.get(room.type, DEFAULT_RULE)(pl, objs, room, inner)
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
