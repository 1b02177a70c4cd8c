"""The house recipe: `generate_house(seed)` lays out footprint, rooms, walls and doors, then
furnishes the rooms (plmd_cli.world.furnish).

`generate_house(seed)` is deterministic: the same seed and options give the same House and the
same JSON bytes. The recipe:
1. footprint: a rectangle, an L or a U (1-3 touching rectangles), 40-250 m2, snapped to 10 cm;
2. rooms: each footprint rectangle is cut recursively (guillotine cuts, rooms >= 2.2 m wide), then
   typed (largest = living room, smallest = bathroom, a room next to the living room = kitchen,
   long narrow rooms = hallway, the rest bedrooms / dining room / office);
3. walls: room sides become exterior (0.20 m) or interior (0.10 m) walls, 2.5 m high;
4. doors (>= 0.8 m wide, 2.1 m high) along a spanning tree of the room adjacency graph, so every
   room is reachable; kitchen/dining/living get wider openings;
5. furniture by room-type rules (plmd_cli.world.furnish.ROOM_RULES) with real sizes
   (plmd_cli.world.furniture) and clearances; a connectivity check removes pieces that cut a room off;
6. small objects (book, clock, vase, cup, bottle) on surfaces.
Steps 1-4 live here. All steps draw from one random generator in this order, so a change to one
step changes the draws of every step after it.

Style options (all off by default, so every existing seed keeps its house byte for byte; the
families of plmd_cli.world.families turn them on). Their decisions draw from a second generator
of the same seed, so switching one on does not reshuffle the choices it leaves alone:
- corridors: the chance that a cut of three or more rooms leaves a corridor (0.9-2.0 m wide,
  typed hallway) between its halves;
- open_plan: the chance that the wall between two of living room / kitchen / dining room is not
  built at all (an open-plan space; the opening is recorded as a wall-wide Door);
- merge_rooms: the chance that a bedroom, office or dining room becomes an annex of a neighbour
  (same type and name, no wall between them): L-, T- and U-shaped rooms;
- clutter: a (low, high) range for the house's furniture density (0 = the rules' pieces only);
- wall_tv: the chance that a tv hangs on the wall (above its stand or dresser, or alone) instead
  of standing on it.
"""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.furnish import FurnishStyle, furnish_house
from plmd_cli.world.house import WALL_HEIGHT_M, Door, House, Rect, Room, Wall, snap

EXTERIOR_WALL_M = 0.20
INTERIOR_WALL_M = 0.10
DOOR_HEIGHT_M = 2.1
DOOR_WIDTH_M = 0.9
MIN_ROOM_SIDE_M = 2.2


def generate_house(
    seed: int,
    *,
    min_area: float = 40.0,
    max_area: float = 250.0,
    shape: str | None = None,
    furnish: bool = True,
    wall_height: float = WALL_HEIGHT_M,
    max_rooms: int = 10,
    corridors: float = 0.0,
    open_plan: float = 0.0,
    merge_rooms: float = 0.0,
    clutter: tuple[float, float] = (0.0, 0.0),
    wall_tv: float = 0.0,
) -> House:
    """A seeded, deterministic single-floor house. shape: "rect", "L", "U" or None (random).
    The style options are described in the module docstring."""
    if not (20.0 <= min_area <= max_area <= 600.0):
        raise PlmdError(f"house area range [{min_area}, {max_area}] m2 is invalid; use 20 <= min_area <= max_area <= 600.")
    if shape not in (None, "rect", "L", "U"):
        raise PlmdError(f"house shape {shape!r} is unknown; use rect, L or U.")
    for name, p in (("corridors", corridors), ("open_plan", open_plan), ("merge_rooms", merge_rooms), ("wall_tv", wall_tv)):
        if not 0.0 <= p <= 1.0:
            raise PlmdError(f"{name} {p} is not a probability; use a number from 0 to 1.")
    if not (len(clutter) == 2 and 0.0 <= clutter[0] <= clutter[1] <= 5.0):
        raise PlmdError(f"clutter range {tuple(clutter)} is invalid; use 0 <= low <= high <= 5.")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9A05E]))
    style = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9A05E, 1]))
    area = float(rng.uniform(min_area, max_area))
    if shape is None:
        shape = str(rng.choice(["rect", "L", "U"], p=[0.4, 0.4, 0.2])) if area >= 80 else str(rng.choice(["rect", "L"]))
    pieces = _footprint(rng, area, shape)
    shape = shape if len(pieces) > 1 else "rect"
    if not 2 <= max_rooms <= 24:
        raise PlmdError(f"max_rooms {max_rooms} is invalid; use 2..24.")
    total = int(np.clip(round(area / rng.uniform(12.0, 17.0)), 2, max_rooms))
    areas = np.array([(p[2] - p[0]) * (p[3] - p[1]) for p in pieces])
    counts = np.maximum(1, np.round(total * areas / areas.sum())).astype(int)
    rects: list[Rect] = []
    halls: set[Rect] = set()  # corridor rectangles: typed hallway, never cut into a bathroom
    for p, k in zip(pieces, counts):
        rects += _split(p, int(k), rng, style if corridors > 0 else None, corridors, halls)
    rects = [tuple(round(v, 4) for v in r) for r in rects]
    rects, bath = _carve_bathroom(rects, rng, keep=halls)
    types = _type_rooms(rects, rng, bathroom=bath, hallways={i for i, r in enumerate(rects) if r in halls})
    seen: dict[str, int] = {}
    rooms = []
    for i, (r, t) in enumerate(zip(rects, types)):
        seen[t] = seen.get(t, 0) + 1
        rooms.append(Room(i, t, r))
    for r in rooms:
        r.name = r.type if seen[r.type] == 1 else f"{r.type} {sum(1 for q in rooms[: r.id + 1] if q.type == r.type)}"
    open_pairs, annexes = _open_up(rooms, style, open_plan, merge_rooms)
    walls, doors = _walls_and_doors(rooms, rng, wall_height, open_pairs)
    house = House(int(seed), shape, pieces, rooms, walls, doors, [], wall_height)
    if furnish:
        extras = None
        if clutter[1] > 0 or wall_tv > 0 or annexes:
            extras = FurnishStyle(style, density=float(style.uniform(*clutter)), wall_tv=wall_tv, annexes=annexes)
        house.objects = furnish_house(house, rng, extras)
    return house


# ---------------------------------------------------------------- footprint and rooms


def _footprint(rng: np.random.Generator, area: float, shape: str) -> list[Rect]:
    if shape == "L":
        a, fx, fy = rng.uniform(1.0, 1.5), rng.uniform(0.35, 0.55), rng.uniform(0.35, 0.55)
        d = math.sqrt(area / (1 - fx * fy) / a)
        w = a * d
        dy, wx = snap(d * (1 - fy)), snap(w * (1 - fx))
        w, d = snap(w), snap(d)
        rects = [(0.0, 0.0, w, dy), (0.0, dy, wx, d)]
    elif shape == "U":
        a, fx, fy = rng.uniform(1.2, 1.7), rng.uniform(0.25, 0.4), rng.uniform(0.35, 0.5)
        d = math.sqrt(area / (1 - fx * fy) / a)
        w = a * d
        dy, wing = snap(d * (1 - fy)), snap(w * (1 - fx) / 2)
        w, d = snap(w), snap(d)
        rects = [(0.0, 0.0, w, dy), (0.0, dy, wing, d), (w - wing, dy, w, d)]
    else:
        a = rng.uniform(1.0, 1.7)
        w = math.sqrt(area * a)
        rects = [(0.0, 0.0, snap(w), snap(area / w))]
    if min(min(r[2] - r[0], r[3] - r[1]) for r in rects) < 2.6 or (shape == "U" and (w - 2 * wing) < 2.0):
        return _footprint(rng, area, "rect")
    # Random mirror / transpose so that wings point anywhere.
    flip_x, flip_y, transpose = rng.random(3) < 0.5
    mx = max(r[2] for r in rects)
    my = max(r[3] for r in rects)
    out = []
    for x0, y0, x1, y1 in rects:
        if flip_x:
            x0, x1 = mx - x1, mx - x0
        if flip_y:
            y0, y1 = my - y1, my - y0
        if transpose:
            x0, y0, x1, y1 = y0, x0, y1, x1
        out.append((round(x0, 4), round(y0, 4), round(x1, 4), round(y1, 4)))
    return out


def _split(rect: Rect, n: int, rng: np.random.Generator, style: np.random.Generator | None = None,
           corridors: float = 0.0, halls: set | None = None) -> list[Rect]:
    """Guillotine cuts into n rooms; with a style generator, a cut of >= 3 rooms may leave a
    corridor between its halves (added to `halls`)."""
    x0, y0, x1, y1 = rect
    w, h = x1 - x0, y1 - y0
    if n <= 1:
        return [rect]
    along_x = w >= h  # cut across the longer side
    length = w if along_x else h
    if length < 2 * MIN_ROOM_SIDE_M:
        along_x, length = (not along_x), (h if along_x else w)
        if length < 2 * MIN_ROOM_SIDE_M:
            return [rect]
    k = n // 2
    lo = x0 if along_x else y0
    cut = snap(lo + (k / n + rng.uniform(-0.1, 0.1)) * length)
    cut = min(max(cut, snap(lo + MIN_ROOM_SIDE_M + 0.05)), snap(lo + length - MIN_ROOM_SIDE_M - 0.05))
    if style is not None and n >= 3 and style.random() < corridors:
        width = snap(style.uniform(0.9, 2.0))
        c0 = snap(cut - width / 2)
        c1 = round(c0 + width, 4)
        if c0 - lo >= MIN_ROOM_SIDE_M and lo + length - c1 >= MIN_ROOM_SIDE_M:
            hall = (c0, y0, c1, y1) if along_x else (x0, c0, x1, c1)
            halls.add(tuple(round(v, 4) for v in hall))
            a = (x0, y0, c0, y1) if along_x else (x0, y0, x1, c0)
            b = (c1, y0, x1, y1) if along_x else (x0, c1, x1, y1)
            return _split(a, k, rng, style, corridors, halls) + [hall] + _split(b, n - k - 1, rng, style, corridors, halls)
    if along_x:
        a, b = (x0, y0, cut, y1), (cut, y0, x1, y1)
    else:
        a, b = (x0, y0, x1, cut), (x0, cut, x1, y1)
    return _split(a, k, rng, style, corridors, halls) + _split(b, n - k, rng, style, corridors, halls)


def _shared(a: Rect, b: Rect):
    """The wall segment two rooms share: (axis, coord, lo, hi) or None. axis = direction of the wall."""
    eps = 1e-6
    for c_a, c_b in ((a[2], b[0]), (b[2], a[0])):
        if abs(c_a - c_b) < eps:
            lo, hi = max(a[1], b[1]), min(a[3], b[3])
            if hi - lo > eps:
                return ("y", c_a, lo, hi)
    for c_a, c_b in ((a[3], b[1]), (b[3], a[1])):
        if abs(c_a - c_b) < eps:
            lo, hi = max(a[0], b[0]), min(a[2], b[2])
            if hi - lo > eps:
                return ("x", c_a, lo, hi)
    return None


def _carve_bathroom(rects: list[Rect], rng: np.random.Generator, keep: set = frozenset()) -> tuple[list[Rect], int]:
    """Guillotine rooms come out similar in size; real bathrooms are small. Cut a 2.2-2.6 m slice
    off the smallest room that can spare it and return (rects, index of the bathroom). Rooms in
    `keep` (corridors) are never cut nor made the bathroom."""
    order = sorted((i for i in range(len(rects)) if tuple(round(v, 4) for v in rects[i]) not in keep),
                   key=lambda i: (rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]))
    for i in order[: max(1, len(order) - 1)]:  # never the largest (the living room)
        x0, y0, x1, y1 = rects[i]
        w, h = x1 - x0, y1 - y0
        if w * h < 9.0:
            return rects, i
        along_x = w >= h
        long_side = w if along_x else h
        depth = snap(rng.uniform(2.2, 2.6))
        if long_side - depth < MIN_ROOM_SIDE_M:
            continue
        if along_x:
            bath, rest = (x0, y0, x0 + depth, y1), (x0 + depth, y0, x1, y1)
        else:
            bath, rest = (x0, y0, x1, y0 + depth), (x0, y0 + depth, x1, y1)
        if rng.random() < 0.5:  # the slice from the other end
            bath, rest = ((x1 - depth, y0, x1, y1), (x0, y0, x1 - depth, y1)) if along_x else ((x0, y1 - depth, x1, y1), (x0, y0, x1, y1 - depth))
        bath = tuple(round(v, 4) for v in bath)
        rest = tuple(round(v, 4) for v in rest)
        out = rects[:i] + [bath, rest] + rects[i + 1 :]
        return out, i
    return rects, order[0]


def _type_rooms(rects: list[Rect], rng: np.random.Generator, bathroom: int | None = None,
               hallways: set[int] = frozenset()) -> list[str]:
    n = len(rects)
    area = [(r[2] - r[0]) * (r[3] - r[1]) for r in rects]
    order = sorted((i for i in range(n) if i not in hallways), key=lambda i: -area[i])
    types = ["hallway" if i in hallways else "" for i in range(n)]
    types[order[0]] = "living room"
    if len(order) == 1:
        return types
    types[order[-1] if bathroom is None else bathroom] = "bathroom"
    rest = [i for i in order if not types[i]]
    for i in rest:
        w, h = rects[i][2] - rects[i][0], rects[i][3] - rects[i][1]
        if min(w, h) < 2.6 and max(w, h) / min(w, h) >= 2.3:
            types[i] = "hallway"
    rest = [i for i in rest if not types[i]]
    near_living = [i for i in rest if _shared(rects[i], rects[order[0]]) and _shared(rects[i], rects[order[0]])[3] - _shared(rects[i], rects[order[0]])[2] >= 1.3]
    if rest:
        k = near_living[0] if near_living else rest[0]
        types[k] = "kitchen"
        rest.remove(k)
    plan = ["bedroom", "dining room", "bedroom", "office", "bathroom", "bedroom", "bedroom", "office"]
    if rng.random() < 0.5 and len(rest) >= 3:
        plan[1], plan[2] = plan[2], plan[1]
    for i, t in zip(rest, plan + ["bedroom"] * n):
        types[i] = t
    return types


PUBLIC_ROOMS = ("living room", "kitchen", "dining room")
ANNEX_ROOMS = ("bedroom", "office", "dining room")  # rooms that may become part of a neighbour


def _open_up(rooms: list[Room], style: np.random.Generator, open_plan: float, merge_rooms: float):
    """Which shared walls are not built: (pairs of room indices, {annex index: host index}).

    Open plan: each pair of public rooms sharing >= 1.3 m of wall, with probability open_plan.
    Merged rooms: each annex-type room, with probability merge_rooms, joins the neighbour it shares
    the longest wall with (not a bathroom, hallway or another annex), taking its type and name:
    one room of two rectangles, as real L- and T-shaped rooms are."""
    pairs: set[tuple[int, int]] = set()
    annexes: dict[int, int] = {}
    if open_plan <= 0 and merge_rooms <= 0:
        return pairs, annexes
    n = len(rooms)
    shared = {(i, j): s for i in range(n) for j in range(i + 1, n) if (s := _shared(rooms[i].rect, rooms[j].rect))}
    if open_plan > 0:
        for (i, j), s in sorted(shared.items()):
            if rooms[i].type in PUBLIC_ROOMS and rooms[j].type in PUBLIC_ROOMS and s[3] - s[2] >= 1.3 and style.random() < open_plan:
                pairs.add((i, j))
    if merge_rooms > 0:
        for i, room in enumerate(rooms):
            if room.type not in ANNEX_ROOMS or i in annexes.values() or style.random() >= merge_rooms:
                continue
            hosts = [(s[3] - s[2], j) for (a, b), s in shared.items() if i in (a, b)
                     for j in [b if a == i else a]
                     if rooms[j].type not in ("bathroom", "hallway") and j not in annexes and s[3] - s[2] >= 1.3]
            if not hosts:
                continue
            host = max(hosts)[1]
            annexes[i] = host
            room.type, room.name = rooms[host].type, rooms[host].name
            pairs.add((min(i, host), max(i, host)))
    return pairs, annexes


def _walls_and_doors(rooms: list[Room], rng: np.random.Generator, wall_height: float,
                     open_pairs: set[tuple[int, int]] = frozenset()):
    """Walls and doors; a pair in `open_pairs` shares no wall (one Door spans the whole opening)."""
    n = len(rooms)
    shared = {}
    for i in range(n):
        for j in range(i + 1, n):
            s = _shared(rooms[i].rect, rooms[j].rect)
            if s:
                shared[(i, j)] = s
    # Spanning tree (Prim) from the living room over shared walls long enough for a door.
    # Bathrooms and bedrooms are leaves where possible: nobody walks through a bathroom.
    private = {"bathroom", "bedroom", "office"}
    # (A house too small for a living room grows from its first room.)
    tree, visited = [], {next((i for i, r in enumerate(rooms) if r.type == "living room"), 0)}
    while len(visited) < n:
        best = None
        for (i, j), s in shared.items():
            if (i in visited) == (j in visited) or s[3] - s[2] < DOOR_WIDTH_M + 0.4:
                continue
            parent = i if i in visited else j
            cost = rng.random() + (5.0 if rooms[parent].type in private else 0.0)
            if best is None or cost < best[0]:
                best = (cost, (i, j))
        if best is None:
            break  # cannot happen for guillotine rooms >= 2.2 m; checked by tests
        tree.append(best[1])
        visited.update(best[1])
    tree += sorted(open_pairs - set(tree))
    open_plan = {"living room", "kitchen", "dining room", "hallway"}
    for (i, j), s in shared.items():
        if (i, j) not in tree and rooms[i].type in open_plan and rooms[j].type in open_plan and s[3] - s[2] >= 2.0 and rng.random() < 0.6:
            tree.append((i, j))

    doors: list[Door] = []
    gaps: dict[tuple[int, int], tuple[float, float]] = {}
    for i, j in sorted(tree):
        axis, c, lo, hi = shared[(i, j)]
        if (i, j) in open_pairs:  # no wall at all, and no lintel: the opening is as high as the walls
            start, width, height = lo, hi - lo, wall_height
        else:
            wide = rooms[i].type in open_plan and rooms[j].type in open_plan
            width = min(snap(rng.uniform(1.2, 1.8)), hi - lo - 0.4) if wide else DOOR_WIDTH_M
            width = max(width, DOOR_WIDTH_M)
            start = snap(lo + 0.2 + rng.uniform(0, max(0.0, hi - lo - 0.4 - width)), 0.05)
            height = DOOR_HEIGHT_M
        gaps[(i, j)] = (start, start + width)
        mid = start + width / 2
        x, y = (mid, c) if axis == "x" else (c, mid)
        doors.append(Door(round(x, 4), round(y, 4), axis, round(width, 4), height, (rooms[i].id, rooms[j].id)))

    walls: list[Wall] = []

    def add(axis, c, lo, hi, t, ext, ext_lo=True, ext_hi=True):
        lo2, hi2 = lo - (t / 2 if ext_lo else 0), hi + (t / 2 if ext_hi else 0)
        if hi2 - lo2 < 1e-6:
            return
        if axis == "x":
            walls.append(Wall(round(lo2, 4), c, round(hi2, 4), c, t, wall_height, ext))
        else:
            walls.append(Wall(c, round(lo2, 4), c, round(hi2, 4), t, wall_height, ext))

    for (i, j), (axis, c, lo, hi) in sorted(shared.items()):
        if (i, j) in gaps:
            g0, g1 = gaps[(i, j)]
            add(axis, c, lo, g0, INTERIOR_WALL_M, False, True, False)
            add(axis, c, g1, hi, INTERIOR_WALL_M, False, False, True)
        else:
            add(axis, c, lo, hi, INTERIOR_WALL_M, False)
    # Exterior: each room side minus the parts shared with other rooms.
    for i, r in enumerate(rooms):
        x0, y0, x1, y1 = r.rect
        for axis, c, lo, hi in (("x", y0, x0, x1), ("x", y1, x0, x1), ("y", x0, y0, y1), ("y", x1, y0, y1)):
            covered = sorted(
                (s[2], s[3]) for (a, b), s in shared.items() if i in (a, b) and s[0] == axis and abs(s[1] - c) < 1e-6
            )
            cur = lo
            for s0, s1 in covered + [(hi, hi)]:
                if s0 - cur > 1e-6:
                    add(axis, c, cur, s0, EXTERIOR_WALL_M, True)
                cur = max(cur, s1)
    return walls, doors
