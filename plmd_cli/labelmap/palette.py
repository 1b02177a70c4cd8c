"""Palettes: the fixed colours that turn label grids into visual label maps and back.

A palette is data (`palettes/<name>.json`): reserved entries (unknown = white, free, obstacle,
optionally trajectory and goal), an ordered category list with RGB colours, and aliases that
map other datasets' names onto the palette's own (sofa -> couch, tv_monitor -> tv).
Loading validates the file, so a broken palette fails once, clearly, naming the file.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from plmd_cli.core import resources
from plmd_cli.core.errors import PlmdError

# Label-grid values shared by every module. Category k of a palette is CATEGORY_BASE + k.
UNKNOWN, FREE, OBSTACLE, CATEGORY_BASE = 0, 1, 2, 3

DEFAULT_PALETTE = "plmd"
REQUIRED_RESERVED = ("unknown", "free", "obstacle")
OPTIONAL_RESERVED = ("trajectory", "goal")
# Two palette colours closer than this (Euclidean RGB) cannot be told apart after resampling.
NEAR_DUPLICATE_DISTANCE = 8.0


def normalise_name(name: str) -> str:
    """'Potted_Plant', 'potted-plant' and 'potted plant' are the same category name."""
    return " ".join(name.strip().lower().replace("_", " ").replace("-", " ").split())


def palette_dirs() -> list[Path]:
    """Where palette names are looked up, in order: $PLMD_PALETTE_DIR, ./palettes, the installed
    palettes (plmd_cli.core.resources documents the whole lookup order)."""
    return resources.palette_dirs()


@dataclass(frozen=True)
class Palette:
    name: str
    version: int
    description: str
    reserved: dict[str, tuple[int, int, int]]
    categories: tuple[str, ...]
    category_colors: tuple[tuple[int, int, int], ...]
    aliases: dict[str, str] = field(default_factory=dict)
    source: str = ""

    # ---- identity -------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.categories)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "version": self.version,
            "description": self.description,
            "reserved": {k: list(v) for k, v in self.reserved.items()},
            "categories": [{"name": n, "color": list(c)} for n, c in zip(self.categories, self.category_colors)],
            "aliases": dict(self.aliases),
        }

    @property
    def sha256(self) -> str:
        """Hash of the palette's content (not its file formatting); checkpoints record it."""
        canonical = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    # ---- names ----------------------------------------------------------------------------
    def category_index(self, name: str) -> int:
        """0-based index of a category given its name or an alias; PlmdError if unknown."""
        idx = self.find_category(name)
        if idx is None:
            raise PlmdError(
                f"'{name}' is not a category of palette '{self.name}'; "
                f"choose one of: {', '.join(self.categories)}."
            )
        return idx

    def find_category(self, name: str) -> int | None:
        key = normalise_name(name)
        lookup = {normalise_name(c): i for i, c in enumerate(self.categories)}
        if key in lookup:
            return lookup[key]
        target = {normalise_name(a): t for a, t in self.aliases.items()}.get(key)
        return lookup.get(normalise_name(target)) if target else None

    # ---- colours --------------------------------------------------------------------------
    def label_colors(self) -> np.ndarray:
        """(CATEGORY_BASE + n, 3) uint8 lookup table: row = label value."""
        rows = [self.reserved["unknown"], self.reserved["free"], self.reserved["obstacle"], *self.category_colors]
        return np.asarray(rows, dtype=np.uint8)

    def decode_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Every colour the palette draws and the label it decodes to.

        Trajectory and goal markers are drawn over free space, so they decode to FREE.
        """
        colors = list(self.label_colors())
        labels = list(range(len(colors)))
        for key in OPTIONAL_RESERVED:
            if key in self.reserved:
                colors.append(np.asarray(self.reserved[key], dtype=np.uint8))
                labels.append(FREE)
        return np.asarray(colors, dtype=np.uint8), np.asarray(labels, dtype=np.int16)

    @property
    def min_color_distance(self) -> float:
        colors = self.decode_table()[0].astype(np.float64)
        d = np.linalg.norm(colors[:, None] - colors[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        return float(d.min())

    @property
    def default_tolerance(self) -> float:
        """Largest RGB distance at which a pixel still counts as a palette colour.

        Just under half the closest pair, so a pixel can never be within tolerance of two colours.
        """
        return 0.49 * self.min_color_distance


def _color(value, where: str, path: str) -> tuple[int, int, int]:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or not all(isinstance(v, int) and 0 <= v <= 255 for v in value)
    ):
        raise PlmdError(f"palette file {path}: {where} must be three integers 0-255, got {value!r}.")
    return (int(value[0]), int(value[1]), int(value[2]))


def palette_from_dict(data: dict, source: str = "<dict>") -> Palette:
    """Build and validate a Palette; every problem is one PlmdError naming `source`."""
    if not isinstance(data, dict):
        raise PlmdError(f"palette file {source}: expected a JSON object at the top level.")
    for key in ("name", "reserved", "categories"):
        if key not in data:
            raise PlmdError(f"palette file {source}: missing the '{key}' field.")
    reserved_in = data["reserved"]
    if not isinstance(reserved_in, dict):
        raise PlmdError(f"palette file {source}: 'reserved' must be an object of name -> [r, g, b].")
    for key in REQUIRED_RESERVED:
        if key not in reserved_in:
            raise PlmdError(f"palette file {source}: reserved entry '{key}' is missing.")
    unknown_keys = set(reserved_in) - set(REQUIRED_RESERVED) - set(OPTIONAL_RESERVED)
    if unknown_keys:
        raise PlmdError(f"palette file {source}: unknown reserved entries {sorted(unknown_keys)}.")
    reserved = {k: _color(v, f"reserved '{k}'", source) for k, v in reserved_in.items()}
    if reserved["unknown"] != (255, 255, 255):
        raise PlmdError(f"palette file {source}: 'unknown' must be white [255, 255, 255] (white means unobserved).")

    cats = data["categories"]
    if not isinstance(cats, list) or not cats:
        raise PlmdError(f"palette file {source}: 'categories' must be a non-empty list.")
    names, colors = [], []
    for i, entry in enumerate(cats):
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str) or "color" not in entry:
            raise PlmdError(f"palette file {source}: category #{i} needs a 'name' string and a 'color'.")
        names.append(entry["name"])
        colors.append(_color(entry["color"], f"category '{entry['name']}'", source))
    normalised = [normalise_name(n) for n in names]
    if len(set(normalised)) != len(normalised):
        dup = next(n for n in normalised if normalised.count(n) > 1)
        raise PlmdError(f"palette file {source}: category '{dup}' is listed twice.")

    entries = [(f"reserved '{k}'", c) for k, c in reserved.items()] + [
        (f"category '{n}'", c) for n, c in zip(names, colors)
    ]
    for i in range(len(entries)):
        for j in range(i + 1, len(entries)):
            dist = float(np.linalg.norm(np.subtract(entries[i][1], entries[j][1], dtype=float)))
            if dist < NEAR_DUPLICATE_DISTANCE:
                kind = "the same colour" if dist == 0 else f"nearly the same colour (distance {dist:.1f})"
                raise PlmdError(
                    f"palette file {source}: {entries[i][0]} and {entries[j][0]} have {kind}; "
                    f"make every colour at least {NEAR_DUPLICATE_DISTANCE:.0f} apart."
                )

    aliases = data.get("aliases", {})
    if not isinstance(aliases, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in aliases.items()):
        raise PlmdError(f"palette file {source}: 'aliases' must map names to category names.")
    for alias, target in aliases.items():
        if normalise_name(target) not in normalised:
            raise PlmdError(f"palette file {source}: alias '{alias}' points to '{target}', which is not a category.")

    return Palette(
        name=str(data["name"]),
        version=int(data.get("version", 1)),
        description=str(data.get("description", "")),
        reserved=reserved,
        categories=tuple(names),
        category_colors=tuple(colors),
        aliases=dict(aliases),
        source=source,
    )


def _read_palette_file(path: Path) -> Palette:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PlmdError(f"palette file {path} does not exist.") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"palette file {path} is not valid JSON ({e}); fix or replace the file.") from None
    return palette_from_dict(data, str(path))


def list_palettes() -> list[str]:
    names = set()
    for d in palette_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.json"))
    return sorted(names)


def _palette_path(key: str) -> Path:
    """The file a palette argument names: a path, else NAME.json in the first palette folder that has it."""
    path = Path(key)
    if key.endswith(".json") or path.is_file():
        return path
    for d in palette_dirs():
        candidate = d / f"{key}.json"
        if candidate.is_file():
            return candidate
    raise PlmdError(
        f"unknown palette '{key}'; use one of {', '.join(list_palettes()) or '(none found)'} "
        "or the path of a palette JSON file."
    )


@lru_cache(maxsize=32)
def _load_cached(path: Path) -> Palette:
    return _read_palette_file(path)


def load_palette(name_or_path: str | os.PathLike | Palette = DEFAULT_PALETTE) -> Palette:
    """A shipped palette by name ('plmd', 'semexp', 'mpcat40') or a palette JSON file."""
    if isinstance(name_or_path, Palette):
        return name_or_path
    # Cached by file, not by name: a name can mean another file after a chdir or a new $PLMD_PALETTE_DIR.
    return _load_cached(_palette_path(str(name_or_path)).absolute())


def load_recorded_palette(name: str, sha256: str | None, where: str) -> Palette:
    """The palette a dataset or checkpoint recorded (`name` + content hash), verified.

    The one place a recorded palette checksum is checked: a file written with another version of
    a palette would otherwise decode to silently wrong labels.
    """
    try:
        pal = load_palette(name)
    except PlmdError as e:
        raise PlmdError(f"{where}: its palette cannot be loaded ({e})") from None
    if sha256 and pal.sha256 != sha256:
        raise PlmdError(
            f"{where} was written with a different version of palette '{pal.name}' than the installed one "
            "(sha256 mismatch); use the palette file it was made with."
        )
    return pal
