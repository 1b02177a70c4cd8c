"""House data: rooms, walls, doors and objects of a single-floor house, and its JSON form.

A House is plain data (dataclasses); `plmd_cli.world.layout.generate_house` makes one from a
seed, `plmd_cli.world.sources.scene_from_house` meshes it. The JSON (format "plmd-house-1") is
what `plmd scenes generate` writes: floats rounded to 0.1 mm and keys sorted, so the same house
gives the same bytes on every platform.

Units are metres; rectangles are (x0, y0, x1, y1) in world x/y (plmd_cli.core.grid).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_text
from plmd_cli.world.furniture import KINDS, parts

HOUSE_FORMAT = "plmd-house-1"
Rect = tuple[float, float, float, float]  # x0, y0, x1, y1

WALL_HEIGHT_M = 2.5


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


def snap(v: float, step: float = 0.1) -> float:
    """`v` on a grid of `step` (10 cm by default), rounded to 0.1 mm like the JSON."""
    return round(round(v / step) * step, 4)
