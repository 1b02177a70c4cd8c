"""Which scene an episode's scene_id names: a procedural house, or a file under --scene-dir.

`house-005000` (the name `plmd scenes generate` gives house seed 5000) is generated on the fly
when no --scene-dir is given, so the default held-out episodes need no files. Otherwise the id
is looked up under --scene-dir: as a relative path, by its file name, then by its stem, so a
habitat id such as `hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb` finds `TEEsavR23oF.glb`
or a top-down map `TEEsavR23oF.npz` (any type `plmd_cli.world.load_scene` reads).
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from plmd_cli.core.errors import PlmdError

SCENE_SUFFIXES = (".json", ".npy", ".npz", ".png", ".glb", ".gltf", ".obj", ".ply")
_HOUSE = re.compile(r"^house-(?:([a-z][a-z0-9]*)-)?(\d{6})$")  # house-005000, house-large-006000


def _procedural(m: re.Match) -> str:
    from plmd_cli.world.families import procedural_source

    return procedural_source(int(m.group(2)), m.group(1) or "default")


def _stem(name: str) -> str:
    return Path(name).name.split(".")[0]


def resolve_scene(scene_id: str, scene_dir: str | Path | None) -> str:
    """A source string for plmd_cli.data.collect.load_ref: "procedural:<seed>" or a file path."""
    if scene_dir is None:
        m = _HOUSE.match(scene_id)
        if m:
            return _procedural(m)
        if Path(scene_id).is_file():
            return scene_id
        raise PlmdError(f"scene_id {scene_id!r} is neither a procedural house (house-NNNNNN) nor a file; "
                        "pass --scene-dir with the episode file's scenes.")
    root = Path(scene_dir)
    if not root.is_dir():
        raise PlmdError(f"--scene-dir {root} is not a folder; give the folder that holds the episodes' scene files.")
    for cand in (root / scene_id, root / Path(scene_id).name):
        if cand.is_file() and cand.suffix.lower() in SCENE_SUFFIXES:
            return str(cand)
    stem = _stem(scene_id)
    matches = sorted(p for p in root.rglob(f"{stem}.*") if p.is_file() and p.suffix.lower() in SCENE_SUFFIXES
                     and _stem(p.name) == stem and not p.name.startswith(".") and not p.name.endswith(".categories.json"))
    if matches:
        return str(matches[0])
    m = _HOUSE.match(scene_id)
    if m:
        return _procedural(m)
    raise PlmdError(f"scene_id {scene_id!r} has no scene file under --scene-dir {root} (looked for {Path(scene_id).name} "
                    f"and {stem}.*); add the scene or fix the episode file.")


def load_scene_source(source: str):
    """The Scene for a resolve_scene() source (procedural houses are cached per process)."""
    from plmd_cli.data.collect import load_ref

    return load_ref(source)


def scene_set_id(house_seeds=None, scene_dir: str | Path | None = None, scene_ids=None,
                 family: str = "default") -> str:
    """A short id of the scenes a run covers, for tables that must not mix scene sets."""
    if scene_dir is not None:
        return f"dir:{Path(scene_dir).resolve().name}"
    if house_seeds is not None:
        head = "houses:" if family == "default" else f"houses:{family}:"
        seeds = sorted(int(s) for s in house_seeds)
        if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)):
            return f"{head}{seeds[0]}-{seeds[-1]}"
        return head + hashlib.sha256(",".join(map(str, seeds)).encode()).hexdigest()[:10]
    ids = sorted(set(scene_ids or []))
    matches = [m for m in (_HOUSE.match(s) for s in ids) if m]
    families = {m.group(1) or "default" for m in matches}
    if ids and len(matches) == len(ids) and len(families) == 1:
        return scene_set_id(house_seeds=[int(m.group(2)) for m in matches], family=families.pop())
    return "scenes:" + hashlib.sha256("\n".join(ids).encode()).hexdigest()[:10]
