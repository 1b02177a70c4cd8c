"""Where scenes come from: `load_scene(path)` picks the source by file type.

- house JSON (.json): a procedural house (plmd_cli.world.house), meshed by `scene_from_house`
  (walls with door openings, floors, ceilings, furniture parts); `generate_scene(seed)` makes
  and meshes one without a file;
- mesh (.glb/.gltf/.obj/.ply) with a category table: plmd_cli.world.meshfile;
- top-down map (.npy/.npz in a registered or JSON layout, or a visual label-map .png):
  plmd_cli.world.topdown.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import DEFAULT_PALETTE, load_palette
from plmd_cli.world.house import House, wall_rect
from plmd_cli.world.layout import generate_house
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, MeshBuilder, make_textures
from plmd_cli.world.meshfile import scene_from_mesh_file
from plmd_cli.world.scene import Instance, Scene, grid_for_bounds
from plmd_cli.world.topdown import scene_from_topdown_file
from plmd_cli.world.types import AgentSpec


def load_scene(path, *, agent_radius_m: float = AgentSpec().radius_m, layout: str | None = None,
               metres_per_pixel: float | None = None) -> Scene:
    """A Scene from a house JSON, a mesh (.glb/.gltf/.obj/.ply with a category table), or a
    top-down map (.npy/.npz in any layout of plmd_cli.labelmap.layouts, `layout` when its channel
    count does not say; or a visual label-map .png in the plmd palette). `metres_per_pixel` is
    the cell size of top-down maps that state none (a .png: 5 cm)."""
    path = Path(path)
    if not path.exists():
        raise PlmdError(f"scene file {path} does not exist; generate houses with `plmd scenes generate`.")
    suffix = path.suffix.lower()
    if suffix not in (".json", ".npy", ".npz", ".png", ".glb", ".gltf", ".obj", ".ply"):
        raise PlmdError(f"scene file {path} has an unknown type {suffix!r}; use a house .json, a mesh (.glb/.obj/.ply) or a top-down map (.npy/.npz, or a label-map .png).")
    if suffix == ".json":
        scene = scene_from_house(House.load(path), agent_radius_m=agent_radius_m, name=path.stem)
    elif suffix in (".npy", ".npz", ".png"):
        scene = scene_from_topdown_file(path, agent_radius_m=agent_radius_m, layout=layout,
                                        metres_per_pixel=metres_per_pixel)
    else:
        scene = scene_from_mesh_file(path, agent_radius_m=agent_radius_m)
    scene.path = str(path)
    return scene


def scene_from_house(house, *, agent_radius_m: float = AgentSpec().radius_m, name: str | None = None) -> Scene:
    """Mesh a procedural House (walls with door openings, floors, ceilings, furniture parts)."""
    categories = list(load_palette(DEFAULT_PALETTE).categories)
    mb = MeshBuilder()
    wall_m = STRUCTURE_MATERIALS.index("wall")
    floor_mat = {"kitchen": "floor_tile", "bathroom": "floor_tile", "bedroom": "floor_carpet"}
    h = house.wall_height
    for room in house.rooms:
        x0, y0, x1, y1 = room.rect
        mat = STRUCTURE_MATERIALS.index(floor_mat.get(room.type, "floor_wood"))
        mb.add_box((x0, y0, -0.05, x1, y1, 0.0), 0, mat)
        # Ceiling: one quad facing down, so rays from below see it and the top-down map ignores it.
        mb.add_quad([(x0, y0, h), (x0, y1, h), (x1, y1, h), (x1, y0, h)], 0, STRUCTURE_MATERIALS.index("ceiling"))
    for w in house.walls:
        x0, y0, x1, y1 = wall_rect(w)
        mb.add_box((x0, y0, 0.0, x1, y1, w.height), 0, wall_m)
    for d in house.doors:  # lintel above each opening (a wall-wide one has none)
        if d.height >= h - 1e-6:
            continue
        t = 0.1
        if d.axis == "x":
            box = (d.x - d.width / 2, d.y - t, d.height, d.x + d.width / 2, d.y + t, h)
        else:
            box = (d.x - t, d.y - d.width / 2, d.height, d.x + t, d.y + d.width / 2, h)
        mb.add_box(box, 0, wall_m)
    n_struct = len(STRUCTURE_MATERIALS)
    instances = []
    room_by_id = {r.id: r.name or r.type for r in house.rooms}
    for o in house.objects:
        for part in o.part_boxes():
            mb.add_box(part, o.id, n_struct + o.id - 1, o.yaw, (o.x, o.y, o.z))
        instances.append(
            Instance(o.id, o.category, (o.x, o.y), (o.width, o.depth, o.height), o.yaw, o.z, o.z + o.height, o.kind, room_by_id.get(o.room))
        )
    tris, inst, mat, yaw = mb.arrays()
    textures = make_textures(max([0] + [o.id for o in house.objects]), house.seed)
    bx0, by0, bx1, by1 = house.bounds
    grid = grid_for_bounds(bx0, by0, bx1, by1)
    room_map = np.full(grid.shape, -1, np.int16)
    names = []
    for k, room in enumerate(house.rooms):
        x0, y0, x1, y1 = room.rect
        r0, c0 = grid.world_to_cell(x0, y0)
        r1, c1 = grid.world_to_cell(x1 - 1e-6, y1 - 1e-6)
        room_map[r0 : r1 + 1, c0 : c1 + 1] = k
        names.append(room.name or room.type)
    return Scene(
        name or f"house-{house.seed:06d}", tris, inst, mat, yaw, textures, instances, categories,
        grid=grid, room_map=room_map, room_names=names, agent_radius_m=agent_radius_m, source="house",
    )


def generate_scene(seed: int, **options) -> Scene:
    """`scene_from_house(generate_house(seed, **options))`."""
    return scene_from_house(generate_house(seed, **options))
