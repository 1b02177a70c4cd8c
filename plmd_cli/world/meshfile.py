"""Scenes from mesh files (.glb/.gltf/.obj/.ply, read with trimesh) and their category tables.

Mesh: the mesh file plus a category table `<stem>.categories.json`:
  {"up_axis": "z" | "y", "floor_z": 0.0 (optional; default: the dominant up-facing height),
   "instances": [{"id": 1, "category": "chair", "name": "chair_1"}, ...],
   "face_instance": [0, 0, 1, ...] (optional, one id per face, 0 = structure)}
Faces get their instance from `face_instance`, else from `<stem>.face_instance.npy`, else from
the names of the file's geometries (a glTF node / OBJ object called like an instance's `name`).
glTF files default to y-up (the glTF convention), others to z-up. Categories the palette knows
are spelled the palette's way; others are appended to the scene's category list.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import DEFAULT_PALETTE, canonical_category, load_palette
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, make_textures
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.types import AgentSpec


def _table_path(path: Path) -> Path:
    return path.with_name(path.stem + ".categories.json")


def scene_from_mesh_file(path, *, agent_radius_m: float = AgentSpec().radius_m) -> Scene:
    import trimesh

    path = Path(path)
    table_path = _table_path(path)
    if not table_path.exists():
        raise PlmdError(f"mesh scene {path} needs a category table {table_path.name} next to it (see plmd_cli/world/meshfile.py for the format).")
    try:
        table = json.loads(table_path.read_text(encoding="utf-8"))
        entries = list(table.get("instances", []))
        ids = [int(e["id"]) for e in entries]
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise PlmdError(f"{table_path} is not a valid category table ({type(e).__name__}: {e}); it needs an `instances` list of {{id, category}}.") from e
    if any(i < 1 for i in ids) or len(set(ids)) != len(ids):
        raise PlmdError(f"{table_path} must give unique instance ids >= 1 (0 means structure).")
    try:
        loaded = trimesh.load(path, force=None, process=False)
    except Exception as e:  # trimesh raises many types on corrupt input
        raise PlmdError(f"{path} is not a readable mesh ({type(e).__name__}); export it as .glb, .obj or .ply.") from e
    names_to_id = {str(e["name"]): int(e["id"]) for e in entries if e.get("name")}
    parts_v, parts_f, parts_i = [], [], []
    offset = 0
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            v = trimesh.transform_points(np.asarray(geom.vertices, np.float64), transform)
            parts_v.append(v)
            parts_f.append(np.asarray(geom.faces) + offset)
            iid = names_to_id.get(str(node), names_to_id.get(str(geom_name), 0))
            parts_i.append(np.full(len(geom.faces), iid, np.int32))
            offset += len(v)
    elif isinstance(loaded, trimesh.Trimesh):
        parts_v.append(np.asarray(loaded.vertices, np.float64))
        parts_f.append(np.asarray(loaded.faces))
        parts_i.append(np.zeros(len(loaded.faces), np.int32))
    if not parts_f:
        raise PlmdError(f"{path} contains no triangles; export the scene as a triangle mesh.")
    verts = np.concatenate(parts_v)
    faces = np.concatenate(parts_f)
    face_inst = np.concatenate(parts_i)
    explicit = table.get("face_instance")
    npy = path.with_name(path.stem + ".face_instance.npy")
    if explicit is None and npy.exists():
        explicit = np.load(npy, allow_pickle=False)
    if explicit is not None:
        explicit = np.asarray(explicit, dtype=np.int64).ravel()
        if len(explicit) != len(faces):
            raise PlmdError(f"{table_path}: face_instance has {len(explicit)} entries but {path.name} has {len(faces)} faces; give one instance id per face.")
        face_inst = explicit.astype(np.int32)
    unknown = set(np.unique(face_inst).tolist()) - set(ids) - {0}
    if unknown:
        raise PlmdError(f"{table_path} does not list instance ids {sorted(unknown)[:5]} used by the faces; add them to `instances`.")
    up = str(table.get("up_axis", "y" if path.suffix.lower() in (".glb", ".gltf") else "z")).lower()
    if up == "y":  # habitat / glTF convention: y up, -z forward -> plmd z up
        verts = np.stack([verts[:, 0], -verts[:, 2], verts[:, 1]], axis=1)
    elif up != "z":
        raise PlmdError(f"{table_path}: up_axis must be 'z' or 'y', got {up!r}.")
    tris = verts[faces]
    if "floor_z" in table:
        floor_z = float(table["floor_z"])
    else:
        floor_z = _dominant_floor_height(tris)
    tris = tris.copy()
    tris[:, :, 2] -= floor_z
    palette = load_palette(DEFAULT_PALETTE)
    categories = list(palette.categories)
    instances = []
    n_struct = len(STRUCTURE_MATERIALS)
    order = {iid: k for k, iid in enumerate(sorted(ids))}
    for e in entries:
        cat = e.get("category")
        if cat is not None:
            cat = canonical_category(str(cat), palette)
            if cat not in categories:
                categories.append(cat)
        sel = face_inst == int(e["id"])
        if sel.any():
            p = tris[sel].reshape(-1, 3)
            lo, hi = p.min(0), p.max(0)
        else:
            lo = hi = np.zeros(3)
        instances.append(Instance(int(e["id"]), cat, (float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2),
                                  tuple(float(v) for v in hi - lo), 0.0, float(lo[2]), float(hi[2]), str(e.get("name", cat or ""))))
    lut = np.full(max([0] + ids) + 1, STRUCTURE_MATERIALS.index("wall"), np.int32)
    for iid, k in order.items():
        lut[iid] = n_struct + k  # each instance its own texture
    mat = lut[face_inst]
    return Scene(path.stem, tris, face_inst, mat, np.zeros(len(tris)), make_textures(len(ids), 0), instances, categories,
                 agent_radius_m=agent_radius_m, source="mesh")


def _dominant_floor_height(tris: np.ndarray) -> float:
    """Height of the largest up-facing area (the floor), by 1 cm histogram."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    area = np.linalg.norm(n, axis=1) / 2
    up = n[:, 2] / np.maximum(2 * area, 1e-12) > 0.9
    if not up.any():
        return float(tris[:, :, 2].min())
    z = tris[up, :, 2].mean(axis=1)
    zq = np.round(z, 2)
    vals, inv = np.unique(zq, return_inverse=True)
    weight = np.bincount(inv, weights=area[up])
    return float(vals[int(np.argmax(weight))]) if not math.isnan(weight.max()) else 0.0
