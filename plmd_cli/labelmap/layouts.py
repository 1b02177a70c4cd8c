"""Array layouts: what each channel of a (C, H, W) map array means, so other stacks' maps load as
they are (numpy only).

A layout is data: a name, one role per channel, the cell size it implies and whether its
navigable layer is already eroded by the robot's radius. A role is one of ROLES or else the name
of a category, matched to a palette by name and alias (SemExp's couch -> the plmd palette's
couch, mpcat40's sofa; tv -> tv_monitor, ...). Two kinds follow from the roles:

- top-down maps (a `navigable` channel): complete one-hot maps of a scene, SemExp's / PONI's
  ObjectNav maps; turning them into label grids and scenes needs the rules of
  plmd_cli.world.topdown_layers (speckle closing, the eroded margin, walls);
- partial maps (an `explored` channel): a mapper's state, plmd's own (n+4) tensor; they decode
  here, category > obstacle > explored > unknown, as labelmap.convert.tensor_to_labels does.

Registered: semexp16, poni17 (Gibson), poni23 (MP3D) and `tensor` (the palette's own n+4
tensor); a JSON file with the same fields is a user layout:

    {"name": "mine", "metres_per_pixel": 0.05, "navigable_eroded_m": 0.18,
     "channels": ["navigable", "wall", "chair", "sofa", "bed"]}

Files: `.npy` (the bare array) or `.npz` with the array under `map` (or `semmap`, `sem_map`,
`semantic_map`, or its only 3-D array) and optional `metres_per_pixel` (`resolution`, metres per
cell, is read too), `origin` (x, y of cell (0, 0)'s corner, metres), `layout` (a registered
name or a JSON layout) and `categories` (names of channels 1.. of a navigable-first map).
Detection without --layout: the file's `layout`, else its `categories`, else the one layout
whose channel count matches; none or several is an error that says to pass --layout.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap.convert import tensor_to_labels
from plmd_cli.labelmap.palette import CATEGORY_BASE, OBSTACLE, Palette, normalise_name

NAVIGABLE, WALL, OBSTACLE_ROLE, EXPLORED, AGENT, PAST, IGNORE = (
    "navigable", "wall", "obstacle", "explored", "agent", "past", "ignore")
ROLES = (NAVIGABLE, WALL, OBSTACLE_ROLE, EXPLORED, AGENT, PAST, IGNORE)
TENSOR = "tensor"
MAP_KEYS = ("map", "semmap", "sem_map", "semantic_map")
META_KEYS = ("metres_per_pixel", "resolution", "origin", "layout", "categories")

SEMEXP_CATEGORIES = (
    "chair", "couch", "potted plant", "bed", "toilet", "tv", "dining-table", "oven", "sink",
    "refrigerator", "book", "clock", "vase", "cup", "bottle",
)
MP3D_CATEGORIES = (
    "chair", "table", "picture", "cabinet", "cushion", "sofa", "bed", "chest_of_drawers", "plant",
    "sink", "toilet", "stool", "towel", "tv_monitor", "shower", "bathtub", "counter", "fireplace",
    "gym_equipment", "seating", "clothes",
)
# Both stacks build their navigable layer from habitat's navmesh, which is already eroded by the
# agent's radius; 0.18 m is the radius of SemExp's and plmd's agent (world.types.AgentSpec).
NAVMESH_RADIUS_M = 0.18

BUILTIN = {
    "semexp16": {"description": "SemExp ObjectNav map: navigable (eroded navmesh) + the 15 SemExp categories, 5 cm",
                 "metres_per_pixel": 0.05, "navigable_eroded_m": NAVMESH_RADIUS_M,
                 "channels": [NAVIGABLE, *SEMEXP_CATEGORIES]},
    "poni17": {"description": "PONI Gibson map: floor (eroded navmesh), wall, the 15 SemExp categories, 5 cm",
               "metres_per_pixel": 0.05, "navigable_eroded_m": NAVMESH_RADIUS_M,
               "channels": [NAVIGABLE, WALL, *SEMEXP_CATEGORIES]},
    "poni23": {"description": "PONI MP3D map: floor (eroded navmesh), wall, the 21 MP3D ObjectNav categories, 5 cm",
               "metres_per_pixel": 0.05, "navigable_eroded_m": NAVMESH_RADIUS_M,
               "channels": [NAVIGABLE, WALL, *MP3D_CATEGORIES]},
}


@dataclass(frozen=True)
class Layout:
    name: str
    channels: tuple[str, ...]  # one role (ROLES) or category name per channel
    metres_per_pixel: float | None = None  # the cell size the layout implies; None: not stated
    navigable_eroded_m: float = 0.0  # the navigable layer is the floor eroded by this radius
    description: str = ""
    source: str = ""  # "registry", "palette <name>", or the JSON file / array it came from

    def __post_init__(self) -> None:
        where = self.source or self.name
        if not self.channels:
            raise PlmdError(f"layout {where}: 'channels' must list one role or category per channel.")
        if self.metres_per_pixel is not None and not 0.001 <= self.metres_per_pixel <= 1.0:
            raise PlmdError(f"layout {where}: metres_per_pixel {self.metres_per_pixel} is not a cell size "
                            "(expected 0.001-1 m, SemExp uses 0.05).")
        if not 0.0 <= self.navigable_eroded_m <= 1.0:
            raise PlmdError(f"layout {where}: navigable_eroded_m must lie in [0, 1] metres.")
        for role in (NAVIGABLE, EXPLORED):
            if self.channels.count(role) > 1:
                raise PlmdError(f"layout {where}: only one '{role}' channel is allowed.")
        if (NAVIGABLE in self.channels) == (EXPLORED in self.channels):
            raise PlmdError(f"layout {where} needs exactly one of a 'navigable' channel (a top-down map) "
                            "or an 'explored' channel (a partial map).")

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    @property
    def kind(self) -> str:
        """'topdown' (a complete one-hot map with a navigable layer) or 'partial' (a mapper's state)."""
        return "topdown" if NAVIGABLE in self.channels else "partial"

    def index(self, role: str) -> list[int]:
        return [i for i, r in enumerate(self.channels) if r == role]

    def categories(self) -> list[tuple[int, str]]:
        """(channel, category name) for every category channel, in channel order."""
        return [(i, r) for i, r in enumerate(self.channels) if r not in ROLES]

    def to_dict(self) -> dict:
        return {"name": self.name, "channels": list(self.channels), "metres_per_pixel": self.metres_per_pixel,
                "navigable_eroded_m": self.navigable_eroded_m, "description": self.description}


def layout_from_dict(data, source: str) -> Layout:
    """A validated Layout from the JSON form; every problem is one sentence naming `source`."""
    if not isinstance(data, dict):
        raise PlmdError(f"layout {source}: expected a JSON object with 'name' and 'channels'.")
    unknown = sorted(set(data) - {"name", "channels", "metres_per_pixel", "navigable_eroded_m", "description"})
    if unknown:
        raise PlmdError(f"layout {source}: unknown field(s) {', '.join(unknown)}; use name, channels, "
                        "metres_per_pixel, navigable_eroded_m, description.")
    chans = data.get("channels")
    if not isinstance(chans, list) or not all(isinstance(c, str) and c.strip() for c in chans):
        raise PlmdError(f"layout {source}: 'channels' must be a list of role or category names "
                        f"(roles: {', '.join(ROLES)}).")
    mpp, eroded = data.get("metres_per_pixel"), data.get("navigable_eroded_m", 0.0)
    for key, value in (("metres_per_pixel", mpp), ("navigable_eroded_m", eroded)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise PlmdError(f"layout {source}: '{key}' must be a number of metres, got {value!r}.")
    roles = tuple(normalise_name(c) if normalise_name(c) in ROLES else c.strip() for c in chans)
    return Layout(str(data.get("name") or Path(source).stem), roles,
                  None if mpp is None else float(mpp), float(eroded or 0.0), str(data.get("description", "")), source)


def tensor_layout(palette: Palette) -> Layout:
    """plmd's own map tensor for `palette`: n categories, obstacle, explored, agent, past."""
    return Layout(TENSOR, (*palette.categories, OBSTACLE_ROLE, EXPLORED, AGENT, PAST),
                  description=f"plmd map tensor (n+4) in palette '{palette.name}'", source=f"palette {palette.name}")


def list_layouts() -> list[str]:
    return [*BUILTIN, TENSOR]


def get_layout(name_or_path: str | os.PathLike | Layout, palette: Palette) -> Layout:
    """A registered layout by name, `tensor` (for `palette`), or a JSON layout file."""
    if isinstance(name_or_path, Layout):
        return name_or_path
    key = str(name_or_path)
    if key == TENSOR:
        return tensor_layout(palette)
    if key in BUILTIN:
        return layout_from_dict({"name": key, **BUILTIN[key]}, "registry")
    path = Path(key)
    if path.suffix.lower() == ".json" or path.exists():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise PlmdError(f"layout file {path} does not exist; give a registered layout "
                            f"({', '.join(list_layouts())}) or a JSON layout file.") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise PlmdError(f"layout file {path} is not valid JSON ({e}); fix or replace it.") from None
        return layout_from_dict(data, str(path))
    raise PlmdError(f"unknown layout '{key}'; use one of {', '.join(list_layouts())} or a JSON layout file "
                    "(see plmd_cli/labelmap/layouts.py).")


# ---- files ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LayoutArray:
    """A map array as read from a file, with what the file states about it."""

    path: Path
    array: np.ndarray  # (C, H, W)
    layout: Layout
    metres_per_pixel: float | None  # the file's own value, else the layout's; None: unknown
    scale_source: str  # "file", "layout" or "none"
    origin: tuple[float, float]  # world x, y (metres) of cell (0, 0)'s corner


def load_array(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """(array, metadata) from a .npy, or a .npz (the map under MAP_KEYS or as its only array;
    metadata: whichever META_KEYS it holds). Every failure is one PlmdError naming the file."""
    path = Path(path)
    if not path.exists():
        raise PlmdError(f"{path} does not exist; check the path.")
    try:
        if path.suffix.lower() != ".npz":
            return np.load(path, allow_pickle=False), {}
        with np.load(path, allow_pickle=False) as z:
            files = list(z.files)
            key = next((k for k in MAP_KEYS if k in files), None)
            if key is None:
                arrays = [k for k in files if k not in META_KEYS]
                if len(arrays) != 1:
                    raise PlmdError(f"{path} holds arrays {sorted(files)}; save the (C, H, W) map under the key `map`.")
                key = arrays[0]
            return np.asarray(z[key]), {k: np.asarray(z[k]) for k in META_KEYS if k in files}
    except PlmdError:
        raise
    except Exception as e:  # noqa: BLE001 - numpy raises many types for corrupt or pickled files
        raise PlmdError(f"{path} is not a readable .npy/.npz array file ({type(e).__name__}); "
                        "save the (C, H, W) map with numpy.save or numpy.savez.") from None


def read_layout_array(path: str | os.PathLike, palette: Palette, layout: str | os.PathLike | Layout | None = None) -> LayoutArray:
    """Read a .npy/.npz map array and resolve its layout (given, stored in the file, or detected)."""
    path = Path(path)
    arr, meta = load_array(path)
    if not isinstance(arr, np.ndarray) or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise PlmdError(f"{path} must hold a numeric (C, H, W) array, got dtype {getattr(arr, 'dtype', type(arr))}.")
    if arr.ndim == 2:
        raise PlmdError(f"{path} holds a 2-D {arr.shape} array; save a (C, H, W) map with one channel per "
                        "meaning (an index map m becomes one-hot with np.eye(C)[m].transpose(2, 0, 1)).")
    if arr.ndim != 3 or min(arr.shape[1:]) < 4:
        raise PlmdError(f"{path} holds an array of shape {arr.shape}; a map must be (C, H, W).")
    if not np.isfinite(arr).all():
        raise PlmdError(f"{path} contains NaN or infinite values; a map holds 0/1 (or 0-1) values.")
    if layout is not None:
        lay = get_layout(layout, palette)
    elif "layout" in meta:
        lay = _stored_layout(meta["layout"], path, palette)
    elif "categories" in meta:
        lay = layout_from_dict({"name": path.stem, "channels": [NAVIGABLE, *[str(c) for c in meta["categories"]]],
                                "metres_per_pixel": 0.05}, str(path))
    else:
        lay = detect_layout(arr.shape, palette, path)
    if lay.n_channels != arr.shape[0]:
        raise PlmdError(f"{path} has {arr.shape[0]} channels but layout '{lay.name}' has {lay.n_channels}; "
                        f"pass the --layout that matches ({_counts(palette)}) or a JSON layout file.")
    mpp, source = _stated_scale(meta, path)
    if mpp is None and lay.metres_per_pixel is not None:
        mpp, source = lay.metres_per_pixel, "layout"
    origin = (0.0, 0.0)
    if "origin" in meta:
        o = meta["origin"].ravel()
        if o.size != 2 or not np.isfinite(o).all():
            raise PlmdError(f"{path}: `origin` must be two numbers (x, y of cell (0, 0)'s corner, metres).")
        origin = (float(o[0]), float(o[1]))
    return LayoutArray(path, arr, lay, mpp, source, origin)


def _stored_layout(value: np.ndarray, path: Path, palette: Palette) -> Layout:
    text = str(value.item() if value.ndim == 0 else value.ravel()[0])
    if text.lstrip().startswith("{"):
        try:
            return layout_from_dict(json.loads(text), f"{path} (its `layout`)")
        except json.JSONDecodeError as e:
            raise PlmdError(f"{path}: its `layout` entry is not valid JSON ({e}); store a layout name or JSON object.") from None
    return get_layout(text, palette)


def _stated_scale(meta: dict, path: Path) -> tuple[float | None, str]:
    for key in ("metres_per_pixel", "resolution"):
        if key in meta:
            value = meta[key].ravel()
            if value.size != 1 or not (0.001 <= float(value[0]) <= 1.0):
                raise PlmdError(f"{path}: `{key}` = {value.tolist()} is not a cell size in metres (expected 0.001-1, "
                                "SemExp uses 0.05); fix the value or drop the key.")
            return float(value[0]), "file"
    return None, "none"


def _counts(palette: Palette) -> str:
    parts = [f"{name}: {len(spec['channels'])}" for name, spec in BUILTIN.items()]
    return ", ".join(parts + [f"tensor for palette '{palette.name}': {palette.n + 4}"])


def detect_layout(shape: tuple[int, ...], palette: Palette, path: Path | str = "the map") -> Layout:
    """The single registered layout with this many channels; an error when none or several fit."""
    c = int(shape[0])
    fits = [name for name, spec in BUILTIN.items() if len(spec["channels"]) == c]
    if c == palette.n + 4:
        fits.append(TENSOR)
    if len(fits) == 1:
        return get_layout(fits[0], palette)
    if len(fits) > 1:
        raise PlmdError(f"{path} has {c} channels, which fits layouts {', '.join(fits)}; pass --layout with the one it is in.")
    last = [name for name, spec in BUILTIN.items() if len(spec["channels"]) == shape[-1]]
    if len(shape) == 3 and last and shape[0] > 64:
        raise PlmdError(f"{path} looks channel-last {tuple(shape)}; save it as (C, H, W) with np.moveaxis(m, -1, 0).")
    raise PlmdError(f"{path} has {c} channels, which matches no registered layout ({_counts(palette)}); "
                    "pass --layout NAME, or --layout FILE.json naming each channel (see plmd_cli/labelmap/layouts.py).")


# ---- categories and partial maps -----------------------------------------------------------------


def canonical_category(name: str, palette: Palette) -> str:
    """The palette's spelling of a category name or alias; the name itself when it lacks it."""
    k = palette.find_category(name)
    return name if k is None else palette.categories[k]


def category_labels(names, palette: Palette) -> tuple[list[int], dict[str, str], list[str]]:
    """Per category name its label in `palette` (OBSTACLE when the palette lacks it), the names
    spelled differently in the palette ({name: palette name}) and the names it lacks."""
    labels, renamed, unmapped = [], {}, []
    for name in names:
        k = palette.find_category(name)
        if k is None:
            labels.append(OBSTACLE)
            if name not in unmapped:
                unmapped.append(name)
            continue
        labels.append(CATEGORY_BASE + k)
        if palette.categories[k] != name:
            renamed[name] = palette.categories[k]
    return labels, renamed, unmapped


def partial_to_labels(arr: np.ndarray, layout: Layout, palette: Palette, threshold: float = 0.5) -> np.ndarray:
    """A partial map in `layout` -> label grid in `palette`: the layout's channels regrouped into
    the palette's tensor (a category the palette lacks counts as obstacle), then tensor_to_labels."""
    if layout.kind != "partial":
        raise PlmdError(f"layout '{layout.name}' is a top-down map; read it with plmd_cli.world.topdown_layers.read_map_labels.")
    n = palette.n
    tensor = np.zeros((n + 4, *arr.shape[1:]), np.float32)
    chans = layout.categories()
    for (ch, _), lab in zip(chans, category_labels([name for _, name in chans], palette)[0]):
        dst = n if lab == OBSTACLE else lab - CATEGORY_BASE
        np.maximum(tensor[dst], arr[ch], out=tensor[dst])
    for ch in layout.index(WALL) + layout.index(OBSTACLE_ROLE):
        np.maximum(tensor[n], arr[ch], out=tensor[n])
    tensor[n + 1] = arr[layout.index(EXPLORED)[0]]
    return tensor_to_labels(tensor, threshold)
