"""Procedural single-floor houses: footprint, rooms, walls, doors, furniture, small objects.

`generate_house(seed)` is deterministic: the same seed and options give the same House and the
same JSON bytes. The recipe:
1. footprint: a rectangle, an L or a U (1-3 touching rectangles), 40-250 m2, snapped to 10 cm;
2. rooms: each footprint rectangle is cut recursively (guillotine cuts, rooms >= 2.2 m wide), then
   typed (largest = living room, smallest = bathroom, a room next to the living room = kitchen,
   long narrow rooms = hallway, the rest bedrooms / dining room / office);
3. walls: room sides become exterior (0.20 m) or interior (0.10 m) walls, 2.5 m high;
4. doors (>= 0.8 m wide, 2.1 m high) along a spanning tree of the room adjacency graph, so every
   room is reachable; kitchen/dining/living get wider openings;
5. furniture by room-type rules (see `_furnish_*`) with real sizes (plmd_cli.world.furniture)
   and clearances; a connectivity check removes pieces that cut a room off;
6. small objects (book, clock, vase, cup, bottle) on surfaces.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_text
from plmd_cli.world.furniture import KINDS, SURFACE_COUNT, SURFACE_DRESSING, parts

HOUSE_FORMAT = "plmd-house-1"
Rect = tuple[float, float, float, float]  # x0, y0, x1, y1

EXTERIOR_WALL_M = 0.20
INTERIOR_WALL_M = 0.10
WALL_HEIGHT_M = 2.5
DOOR_HEIGHT_M = 2.1
DOOR_WIDTH_M = 0.9
MIN_ROOM_SIDE_M = 2.2
_CELL = 0.05  # placement grid


@dataclass
class Room:
    id: int
    type: str
    rect: Rect
    name: str = ""

    @property
    def area(self) -> float:
        x0, y0, x1, y1 = self.rect
        return (x1 - x0) * (y1 - y0)


@dataclass
class Wall:
    """Axis-aligned wall box: centreline (x0, y0)-(x1, y1), thickness across it."""

    x0: float
    y0: float
    x1: float
    y1: float
    thickness: float
    height: float
    exterior: bool


def wall_rect(w: Wall) -> Rect:
    """The wall's footprint rectangle."""
    t = w.thickness / 2
    if w.y0 == w.y1:  # runs along x
        return (min(w.x0, w.x1), w.y0 - t, max(w.x0, w.x1), w.y0 + t)
    return (w.x0 - t, min(w.y0, w.y1), w.x0 + t, max(w.y0, w.y1))


@dataclass
class Door:
    x: float  # centre of the opening
    y: float
    axis: str  # "x": the wall runs along x; "y": along y
    width: float
    height: float
    rooms: tuple[int, int]


@dataclass
class HouseObject:
    """One object. Local frame: width along local x, depth along local y (front = +y);
    yaw rotates local into world (yaw 0 = front faces +y). z is the bottom height."""

    id: int
    kind: str
    category: str | None
    x: float
    y: float
    yaw: float
    width: float
    depth: float
    height: float
    z: float = 0.0
    room: int = -1
    parent: int | None = None

    def footprint(self) -> Rect:
        """World-axis bounding rectangle (exact for yaw in multiples of 90 degrees)."""
        c, s = abs(math.cos(self.yaw)), abs(math.sin(self.yaw))
        hx = (self.width * c + self.depth * s) / 2
        hy = (self.width * s + self.depth * c) / 2
        return (self.x - hx, self.y - hy, self.x + hx, self.y + hy)

    def part_boxes(self):
        return parts(KINDS[self.kind].shape if self.kind in KINDS else "box", self.width, self.depth, self.height)


@dataclass
class House:
    seed: int
    shape: str
    footprint: list[Rect]
    rooms: list[Room]
    walls: list[Wall]
    doors: list[Door]
    objects: list[HouseObject] = field(default_factory=list)
    wall_height: float = WALL_HEIGHT_M
    format: str = HOUSE_FORMAT

    @property
    def area(self) -> float:
        return float(sum((r[2] - r[0]) * (r[3] - r[1]) for r in self.footprint))

    @property
    def bounds(self) -> Rect:
        a = np.array(self.footprint)
        return (float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 2].max()), float(a[:, 3].max()))

    def to_dict(self) -> dict:
        return _rounded(asdict(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n"

    def save(self, path) -> Path:
        return atomic_write_text(path, self.to_json())

    @classmethod
    def from_dict(cls, d: dict, source: str = "house JSON") -> "House":
        if not isinstance(d, dict) or d.get("format") != HOUSE_FORMAT:
            fmt = d.get("format") if isinstance(d, dict) else None
            raise PlmdError(f"{source} has format {fmt!r}, expected {HOUSE_FORMAT!r}; regenerate it with `plmd scenes generate`.")
        return cls(
            seed=int(d["seed"]),
            shape=d["shape"],
            footprint=[tuple(r) for r in d["footprint"]],
            rooms=[Room(r["id"], r["type"], tuple(r["rect"]), r.get("name", "")) for r in d["rooms"]],
            walls=[Wall(**w) for w in d["walls"]],
            doors=[Door(**{**dd, "rooms": tuple(dd["rooms"])}) for dd in d["doors"]],
            objects=[HouseObject(**o) for o in d["objects"]],
            wall_height=float(d.get("wall_height", WALL_HEIGHT_M)),
        )

    @classmethod
    def load(cls, path) -> "House":
        path = Path(path)
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            return cls.from_dict(d, source=str(path))
        except PlmdError:
            raise
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise PlmdError(f"{path} is not a readable plmd house JSON ({type(e).__name__}: {e}); regenerate it with `plmd scenes generate`.") from e


def _rounded(obj):
    """Round floats to 0.1 mm so JSON bytes are stable across platforms."""
    if isinstance(obj, float):
        return round(obj, 4) + 0.0
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_rounded(v) for v in obj]
    return obj


def _snap(v: float, step: float = 0.1) -> float:
    return round(round(v / step) * step, 4)


# ---------------------------------------------------------------- footprint and rooms


def _footprint(rng: np.random.Generator, area: float, shape: str) -> list[Rect]:
    if shape == "L":
        a, fx, fy = rng.uniform(1.0, 1.5), rng.uniform(0.35, 0.55), rng.uniform(0.35, 0.55)
        d = math.sqrt(area / (1 - fx * fy) / a)
        w = a * d
        dy, wx = _snap(d * (1 - fy)), _snap(w * (1 - fx))
        w, d = _snap(w), _snap(d)
        rects = [(0.0, 0.0, w, dy), (0.0, dy, wx, d)]
    elif shape == "U":
        a, fx, fy = rng.uniform(1.2, 1.7), rng.uniform(0.25, 0.4), rng.uniform(0.35, 0.5)
        d = math.sqrt(area / (1 - fx * fy) / a)
        w = a * d
        dy, wing = _snap(d * (1 - fy)), _snap(w * (1 - fx) / 2)
        w, d = _snap(w), _snap(d)
        rects = [(0.0, 0.0, w, dy), (0.0, dy, wing, d), (w - wing, dy, w, d)]
    else:
        a = rng.uniform(1.0, 1.7)
        w = math.sqrt(area * a)
        rects = [(0.0, 0.0, _snap(w), _snap(area / w))]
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


def _split(rect: Rect, n: int, rng: np.random.Generator) -> list[Rect]:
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
    cut = _snap(lo + (k / n + rng.uniform(-0.1, 0.1)) * length)
    cut = min(max(cut, _snap(lo + MIN_ROOM_SIDE_M + 0.05)), _snap(lo + length - MIN_ROOM_SIDE_M - 0.05))
    if along_x:
        a, b = (x0, y0, cut, y1), (cut, y0, x1, y1)
    else:
        a, b = (x0, y0, x1, cut), (x0, cut, x1, y1)
    return _split(a, k, rng) + _split(b, n - k, rng)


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


def _carve_bathroom(rects: list[Rect], rng: np.random.Generator) -> tuple[list[Rect], int]:
    """Guillotine rooms come out similar in size; real bathrooms are small. Cut a 2.2-2.6 m slice
    off the smallest room that can spare it and return (rects, index of the bathroom)."""
    order = sorted(range(len(rects)), key=lambda i: (rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]))
    for i in order[: max(1, len(order) - 1)]:  # never the largest (the living room)
        x0, y0, x1, y1 = rects[i]
        w, h = x1 - x0, y1 - y0
        if w * h < 9.0:
            return rects, i
        along_x = w >= h
        long_side = w if along_x else h
        depth = _snap(rng.uniform(2.2, 2.6))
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


def _type_rooms(rects: list[Rect], rng: np.random.Generator, bathroom: int | None = None) -> list[str]:
    n = len(rects)
    area = [(r[2] - r[0]) * (r[3] - r[1]) for r in rects]
    order = sorted(range(n), key=lambda i: -area[i])
    types = [""] * n
    types[order[0]] = "living room"
    if n == 1:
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


def _walls_and_doors(rooms: list[Room], rng: np.random.Generator, wall_height: float):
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
    tree, visited = [], {0 if rooms[0].type == "living room" else next(i for i, r in enumerate(rooms) if r.type == "living room")}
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
    open_plan = {"living room", "kitchen", "dining room", "hallway"}
    for (i, j), s in shared.items():
        if (i, j) not in tree and rooms[i].type in open_plan and rooms[j].type in open_plan and s[3] - s[2] >= 2.0 and rng.random() < 0.6:
            tree.append((i, j))

    doors: list[Door] = []
    gaps: dict[tuple[int, int], tuple[float, float]] = {}
    for i, j in sorted(tree):
        axis, c, lo, hi = shared[(i, j)]
        wide = rooms[i].type in open_plan and rooms[j].type in open_plan
        width = min(_snap(rng.uniform(1.2, 1.8)), hi - lo - 0.4) if wide else DOOR_WIDTH_M
        width = max(width, DOOR_WIDTH_M)
        start = _snap(lo + 0.2 + rng.uniform(0, max(0.0, hi - lo - 0.4 - width)), 0.05)
        gaps[(i, j)] = (start, start + width)
        mid = start + width / 2
        x, y = (mid, c) if axis == "x" else (c, mid)
        doors.append(Door(round(x, 4), round(y, 4), axis, round(width, 4), DOOR_HEIGHT_M, (rooms[i].id, rooms[j].id)))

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


# ---------------------------------------------------------------- furniture placement


class _Placer:
    """Occupancy bookkeeping on a 5 cm grid: `solid` footprints, `reserved` clearances/door zones."""

    def __init__(self, house: House, rng: np.random.Generator):
        bx0, by0, bx1, by1 = house.bounds
        self.ox, self.oy = bx0 - 0.5, by0 - 0.5
        self.h = int(math.ceil((by1 - by0 + 1.0) / _CELL))
        self.w = int(math.ceil((bx1 - bx0 + 1.0) / _CELL))
        self.solid = np.zeros((self.h, self.w), bool)
        self.reserved = np.zeros((self.h, self.w), bool)
        self.house, self.rng = house, rng
        self.next_id = 1
        for d in house.doors:
            half = d.width / 2 + 0.05
            if d.axis == "x":
                self._mark(self.reserved, (d.x - half, d.y - 0.8, d.x + half, d.y + 0.8))
            else:
                self._mark(self.reserved, (d.x - 0.8, d.y - half, d.x + 0.8, d.y + half))

    def _sl(self, r: Rect):
        c0 = int(math.floor((r[0] - self.ox) / _CELL + 1e-6))
        c1 = int(math.ceil((r[2] - self.ox) / _CELL - 1e-6))
        r0 = int(math.floor((r[1] - self.oy) / _CELL + 1e-6))
        r1 = int(math.ceil((r[3] - self.oy) / _CELL - 1e-6))
        return slice(max(r0, 0), max(r1, 0)), slice(max(c0, 0), max(c1, 0))

    def _mark(self, mask, r: Rect):
        mask[self._sl(r)] = True

    def _any(self, mask, r: Rect) -> bool:
        return bool(mask[self._sl(r)].any())

    @staticmethod
    def _inside(r: Rect, inner: Rect) -> bool:
        return r[0] >= inner[0] - 1e-6 and r[1] >= inner[1] - 1e-6 and r[2] <= inner[2] + 1e-6 and r[3] <= inner[3] + 1e-6

    def fits(self, fp: Rect, clear: list[Rect], inner: Rect) -> bool:
        if not self._inside(fp, inner) or self._any(self.solid, fp) or self._any(self.reserved, fp):
            return False
        return all(self._inside(c, inner) and not self._any(self.solid, c) for c in clear)

    def add(self, objects: list, kind: str, x, y, yaw, room: int, size=None, z=0.0, parent=None, clear=()) -> HouseObject:
        k = KINDS[kind]
        w, d, h = size or k.size
        o = HouseObject(self.next_id, kind, k.category, round(float(x), 4), round(float(y), 4), round(float(yaw), 6) + 0.0,
                        round(w, 4), round(d, 4), round(h, 4), round(z, 4), room, parent)
        self.next_id += 1
        objects.append(o)
        if parent is None:
            self._mark(self.solid, o.footprint())
            for c in clear:
                self._mark(self.reserved, c)
        return o


_SIDES = ("S", "N", "W", "E")
_YAW = {"S": 0.0, "N": math.pi, "W": -math.pi / 2, "E": math.pi / 2}


def _wall_pose(inner: Rect, side: str, w: float, d: float, t: float, gap: float = 0.0):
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


def _front(fp: Rect, side: str, depth: float, extra_w: float = 0.0) -> Rect:
    """Clearance strip of `depth` in front of an object whose back is on `side`."""
    x0, y0, x1, y1 = fp
    if side == "S":
        return (x0 - extra_w, y1, x1 + extra_w, y1 + depth)
    if side == "N":
        return (x0 - extra_w, y0 - depth, x1 + extra_w, y0)
    if side == "W":
        return (x1, y0 - extra_w, x1 + depth, y1 + extra_w)
    return (x0 - depth, y0 - extra_w, x0, y1 + extra_w)


def _against(pl: _Placer, objs, room: Room, inner: Rect, kind: str, *, sides=_SIDES, ts=None, clear=0.6,
             side_clear=0.0, tries=24, size=None):
    """Place `kind` with its back to a wall; returns (object, side) or (None, None)."""
    w, d, h = size or KINDS[kind].size
    rng = pl.rng
    for _ in range(tries):
        side = sides[int(rng.integers(len(sides)))]
        t = float(rng.random()) if ts is None else float(ts[int(rng.integers(len(ts)))])
        x, y, yaw, fp = _wall_pose(inner, side, w, d, t)
        strips = [_front(fp, side, clear, side_clear)] if clear > 0 else []
        if pl.fits(fp, strips, inner):
            return pl.add(objs, kind, x, y, yaw, room.id, size=(w, d, h), clear=strips), side
    return None, None


def _on_top(pl: _Placer, objs, parent: HouseObject, kind: str, at=None):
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


def _corner_plant(pl, objs, room, inner, p=1.0):
    if pl.rng.random() < p:
        return _against(pl, objs, room, inner, "potted_plant", ts=(0.0, 1.0), clear=0.5, tries=12)[0]
    return None


def _furnish_living(pl, objs, room, inner):
    sofa, side = _against(pl, objs, room, inner, "sofa", clear=0.0, ts=(0.3, 0.4, 0.5, 0.6, 0.7))
    if sofa is not None:
        # Coffee table 0.45 m in front of the sofa, the tv on a stand on the opposite wall.
        fx, fy = -math.sin(sofa.yaw), math.cos(sofa.yaw)
        off = sofa.depth / 2 + 0.45 + KINDS["coffee_table"].size[1] / 2
        cx, cy = _snap(sofa.x + fx * off, 0.05), _snap(sofa.y + fy * off, 0.05)
        ct = HouseObject(0, "coffee_table", None, cx, cy, sofa.yaw, *KINDS["coffee_table"].size)
        fp = ct.footprint()
        if pl.fits(fp, [], inner):
            ct = pl.add(objs, "coffee_table", cx, cy, sofa.yaw, room.id, clear=[_front(sofa.footprint(), side, 1.6)])
            for k in pl.rng.choice(["book", "vase", "cup"], size=int(pl.rng.integers(1, 3)), replace=False):
                _on_top(pl, objs, ct, str(k))
        else:
            pl._mark(pl.reserved, _front(sofa.footprint(), side, 0.8))
        opposite = {"S": "N", "N": "S", "W": "E", "E": "W"}[side]
        span = (inner[2] - inner[0] - 1.2) if side in ("S", "N") else (inner[3] - inner[1] - 1.2)
        along = (sofa.x - inner[0] - 0.6) if side in ("S", "N") else (sofa.y - inner[1] - 0.6)
        t = min(max(along / span, 0.0), 1.0) if span > 0 else 0.5
        stand, _ = _against(pl, objs, room, inner, "tv_stand", sides=(opposite,), ts=(t, t, max(t - 0.15, 0), min(t + 0.15, 1)), clear=0.9)
        if stand is None:  # a door is in the way: anywhere on the opposite wall, else a side wall
            stand, _ = _against(pl, objs, room, inner, "tv_stand", sides=(opposite,), clear=0.9)
        if stand is None:
            sides = tuple(x for x in _SIDES if x not in (side, opposite))
            stand, _ = _against(pl, objs, room, inner, "tv_stand", sides=sides, clear=0.9)
        if stand is not None:
            _on_top(pl, objs, stand, "tv", at=(0.0, -0.1))
            if pl.rng.random() < 0.5:
                _on_top(pl, objs, stand, str(pl.rng.choice(["vase", "clock"])), at=(0.5, 0.05))
    _against(pl, objs, room, inner, "armchair", clear=0.7)
    _corner_plant(pl, objs, room, inner)
    _corner_plant(pl, objs, room, inner, p=0.5)
    shelf, _ = _against(pl, objs, room, inner, "shelf", clear=0.7)
    if shelf is not None:
        _dress(pl, objs, shelf)


def _furnish_kitchen(pl, objs, room, inner, eat_in: bool):
    x0, y0, x1, y1 = inner
    sides = sorted(_SIDES, key=lambda s: -((x1 - x0) if s in ("S", "N") else (y1 - y0)))
    order = [sides[int(pl.rng.integers(2))]]
    perp = [s for s in _SIDES if (s in ("S", "N")) != (order[0] in ("S", "N"))]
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
                x, y, yaw, fp = _wall_pose(inner, side, w, d, pos / max(length - w, 1e-6) if length > w else 0.0)
                strip = _front(fp, side, 0.9)
                if pl.fits(fp, [strip], inner):
                    o = pl.add(objs, kind, x, y, yaw, room.id, clear=[strip])
                    placed.add(kind)
                    pos += w
                    if kind in SURFACE_DRESSING and pl.rng.random() < 0.7:
                        _dress(pl, objs, o)
                    break
                pos += 0.1
    if eat_in:
        _dining_set(pl, objs, room, inner, small=True)
    _corner_plant(pl, objs, room, inner, p=0.3)


def _dining_set(pl, objs, room, inner, small=False):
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
        cx = _snap((x0 + x1) / 2 + pl.rng.uniform(-jitter, jitter), 0.05)
        cy = _snap((y0 + y1) / 2 + pl.rng.uniform(-jitter, jitter), 0.05)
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
        chair = pl.add(objs, "chair", _snap(x, 0.01), _snap(y, 0.01), math.atan2(math.sin(cyaw), math.cos(cyaw)), room.id)
        del chair
    pl._mark(pl.reserved, around)
    _dress(pl, objs, table)
    return True


def _furnish_dining(pl, objs, room, inner):
    if not _dining_set(pl, objs, room, inner):
        _dining_set(pl, objs, room, inner, small=True)
    sb, _ = _against(pl, objs, room, inner, "sideboard", clear=0.7)
    if sb is not None:
        _dress(pl, objs, sb)
    _corner_plant(pl, objs, room, inner, p=0.7)


def _furnish_bedroom(pl, objs, room, inner):
    x0, y0, x1, y1 = inner
    kind = "double_bed" if min(x1 - x0, y1 - y0) >= 3.0 else "single_bed"
    bw, bd, bh = KINDS[kind].size
    ns_w = KINDS["nightstand"].size[0]
    for _ in range(16):
        side = _SIDES[int(pl.rng.integers(4))]
        t = float(pl.rng.uniform(0.2, 0.8))
        x, y, yaw, fp = _wall_pose(inner, side, bw + 2 * ns_w, bd, t)
        bx, by = x, y
        bed = HouseObject(0, kind, None, bx, by, yaw, bw, bd, bh)
        bfp = bed.footprint()
        clear = [_front(bfp, side, 0.7, 0.6)]
        if pl.fits(bfp, clear, inner):
            bed = pl.add(objs, kind, bx, by, yaw, room.id, clear=clear)
            c, s = math.cos(yaw), math.sin(yaw)
            for sgn in (-1, 1):
                u = sgn * (bw / 2 + ns_w / 2 + 0.02)
                v = -bd / 2 + KINDS["nightstand"].size[1] / 2
                nx, ny = bx + c * u - s * v, by + s * u + c * v
                ns = HouseObject(0, "nightstand", None, nx, ny, yaw, *KINDS["nightstand"].size)
                if pl.fits(ns.footprint(), [], inner):
                    ns = pl.add(objs, "nightstand", _snap(nx, 0.01), _snap(ny, 0.01), yaw, room.id)
                    if pl.rng.random() < 0.8:
                        _dress(pl, objs, ns)
            break
    dresser, _ = _against(pl, objs, room, inner, "dresser", clear=0.7)
    if dresser is not None:
        if pl.rng.random() < 0.3:
            _on_top(pl, objs, dresser, "tv", at=(0.0, 0.0))
        else:
            _dress(pl, objs, dresser)
    if (x1 - x0) * (y1 - y0) > 13 and pl.rng.random() < 0.5:
        _desk_set(pl, objs, room, inner)
    _corner_plant(pl, objs, room, inner, p=0.5)


def _desk_set(pl, objs, room, inner):
    desk, side = _against(pl, objs, room, inner, "desk", clear=1.0)
    if desk is None:
        return
    fx, fy = -math.sin(desk.yaw), math.cos(desk.yaw)
    off = desk.depth / 2 + KINDS["chair"].size[1] / 2 - 0.1
    # The chair faces the desk: its front (+y local) points back at the desk.
    pl.add(objs, "chair", _snap(desk.x + fx * off, 0.01), _snap(desk.y + fy * off, 0.01),
           math.atan2(math.sin(desk.yaw + math.pi), math.cos(desk.yaw + math.pi)), room.id)
    _dress(pl, objs, desk)


def _furnish_bathroom(pl, objs, room, inner):
    _against(pl, objs, room, inner, "bathtub", clear=0.6, ts=(0.0, 1.0), tries=12)
    _against(pl, objs, room, inner, "toilet", clear=0.6, side_clear=0.1)
    sink, _ = _against(pl, objs, room, inner, "bathroom_sink", clear=0.6)
    if sink is not None and pl.rng.random() < 0.7:
        _dress(pl, objs, sink)
    _corner_plant(pl, objs, room, inner, p=0.2)


def _furnish_office(pl, objs, room, inner):
    _desk_set(pl, objs, room, inner)
    shelf, _ = _against(pl, objs, room, inner, "shelf", clear=0.7)
    if shelf is not None:
        _dress(pl, objs, shelf)
    cab, _ = _against(pl, objs, room, inner, "cabinet", clear=0.7)
    if cab is not None and pl.rng.random() < 0.6:
        _dress(pl, objs, cab)
    _corner_plant(pl, objs, room, inner, p=0.6)


def _furnish_hallway(pl, objs, room, inner):
    if pl.rng.random() < 0.6:
        cab, _ = _against(pl, objs, room, inner, "cabinet", clear=1.0)
        if cab is not None:
            _dress(pl, objs, cab)
    _corner_plant(pl, objs, room, inner, p=0.5)


def _dress(pl, objs, surface: HouseObject):
    table = SURFACE_DRESSING.get(surface.kind)
    if not table:
        return
    lo, hi = SURFACE_COUNT.get(surface.kind, (1, 2))
    kinds = sorted(table)
    p = np.array([table[k] for k in kinds], float)
    for _ in range(int(pl.rng.integers(lo, hi + 1))):
        _on_top(pl, objs, surface, kinds[int(pl.rng.choice(len(kinds), p=p / p.sum()))])


# ---------------------------------------------------------------- connectivity


def _free_components(house: House, objects: list[HouseObject], pl: _Placer, radius: float):
    inside = np.zeros_like(pl.solid)
    room_cells = []
    for r in house.rooms:
        m = np.zeros_like(inside)
        m[pl._sl(r.rect)] = True
        room_cells.append(m)
        inside |= m
    blocked = ~inside
    for wl in house.walls:
        pl._mark(blocked, wall_rect(wl))
    for o in objects:
        if o.parent is None:
            pl._mark(blocked, o.footprint())
    clearance = ndimage.distance_transform_edt(~blocked) * _CELL
    free = clearance >= radius + _CELL / 2
    lab, n = ndimage.label(free)
    return lab, n, room_cells


def _disconnected_rooms(house, objects, pl, radius=0.18) -> list[int]:
    lab, n, room_cells = _free_components(house, objects, pl, radius)
    if n == 0:
        return list(range(len(house.rooms)))
    main = int(np.argmax(np.bincount(lab.ravel())[1:])) + 1
    return [i for i, m in enumerate(room_cells) if not (lab[m] == main).any()]


def generate_house(
    seed: int,
    *,
    min_area: float = 40.0,
    max_area: float = 250.0,
    shape: str | None = None,
    furnish: bool = True,
    wall_height: float = WALL_HEIGHT_M,
) -> House:
    """A seeded, deterministic single-floor house. shape: "rect", "L", "U" or None (random)."""
    if not (20.0 <= min_area <= max_area <= 600.0):
        raise PlmdError(f"house area range [{min_area}, {max_area}] m2 is invalid; use 20 <= min_area <= max_area <= 600.")
    if shape not in (None, "rect", "L", "U"):
        raise PlmdError(f"house shape {shape!r} is unknown; use rect, L or U.")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9A05E]))
    area = float(rng.uniform(min_area, max_area))
    if shape is None:
        shape = str(rng.choice(["rect", "L", "U"], p=[0.4, 0.4, 0.2])) if area >= 80 else str(rng.choice(["rect", "L"]))
    pieces = _footprint(rng, area, shape)
    shape = shape if len(pieces) > 1 else "rect"
    total = int(np.clip(round(area / rng.uniform(12.0, 17.0)), 2, 10))
    areas = np.array([(p[2] - p[0]) * (p[3] - p[1]) for p in pieces])
    counts = np.maximum(1, np.round(total * areas / areas.sum())).astype(int)
    rects: list[Rect] = []
    for p, k in zip(pieces, counts):
        rects += _split(p, int(k), rng)
    rects = [tuple(round(v, 4) for v in r) for r in rects]
    rects, bath = _carve_bathroom(rects, rng)
    types = _type_rooms(rects, rng, bathroom=bath)
    seen: dict[str, int] = {}
    rooms = []
    for i, (r, t) in enumerate(zip(rects, types)):
        seen[t] = seen.get(t, 0) + 1
        rooms.append(Room(i, t, r))
    for r in rooms:
        r.name = r.type if seen[r.type] == 1 else f"{r.type} {sum(1 for q in rooms[: r.id + 1] if q.type == r.type)}"
    walls, doors = _walls_and_doors(rooms, rng, wall_height)
    house = House(int(seed), shape, pieces, rooms, walls, doors, [], wall_height)
    if furnish:
        house.objects = _furnish(house, rng)
    return house


def _furnish(house: House, rng: np.random.Generator) -> list[HouseObject]:
    pl = _Placer(house, rng)
    objs: list[HouseObject] = []
    has_dining = any(r.type == "dining room" for r in house.rooms)
    for room in house.rooms:
        x0, y0, x1, y1 = room.rect
        inner = (x0 + 0.1, y0 + 0.1, x1 - 0.1, y1 - 0.1)
        t = room.type
        if t == "living room":
            _furnish_living(pl, objs, room, inner)
            if len(house.rooms) <= 2:
                _furnish_kitchen(pl, objs, room, inner, eat_in=False)
        elif t == "kitchen":
            _furnish_kitchen(pl, objs, room, inner, eat_in=not has_dining and room.area > 12)
        elif t == "dining room":
            _furnish_dining(pl, objs, room, inner)
        elif t == "bedroom":
            _furnish_bedroom(pl, objs, room, inner)
        elif t == "bathroom":
            _furnish_bathroom(pl, objs, room, inner)
        elif t == "office":
            _furnish_office(pl, objs, room, inner)
        else:
            _furnish_hallway(pl, objs, room, inner)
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
