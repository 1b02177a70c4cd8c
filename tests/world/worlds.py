"""Small hand-built scenes with known geometry for the world tests."""

from __future__ import annotations

import numpy as np

from plmd_cli.core.grid import GridSpec
from plmd_cli.world.mesh import MeshBuilder, make_textures
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.topdown import scene_from_topdown

CATS = ["chair", "couch", "potted plant", "bed", "toilet", "tv", "dining-table", "oven", "sink",
        "refrigerator", "book", "clock", "vase", "cup", "bottle"]


def box_room_map(size_m: float = 4.0, res: float = 0.05, chair_at=None) -> tuple[np.ndarray, GridSpec]:
    """(16, H, W) one-hot map: a square room of floor from (0, 0) to (size, size) with a 0.5 m
    unknown border (which extrudes into walls), optionally a 0.4 m chair blob centred at chair_at."""
    n = int(round((size_m + 1.0) / res))
    onehot = np.zeros((16, n, n), bool)
    b = int(round(0.5 / res))
    onehot[0, b : n - b, b : n - b] = True
    if chair_at is not None:
        x, y = chair_at
        c0, r0 = int(round((x + 0.5 - 0.2) / res)), int(round((y + 0.5 - 0.2) / res))
        onehot[1, r0 : r0 + 8, c0 : c0 + 8] = True
        onehot[0, r0 : r0 + 8, c0 : c0 + 8] = False
    return onehot, GridSpec(n, n, res, -0.5, -0.5)


def box_room_scene(**kw) -> Scene:
    onehot, grid = box_room_map(**kw)
    return scene_from_topdown(onehot, grid, CATS, name="box-room")


def pole_scene(bearing_deg: float, distance_m: float = 3.0) -> Scene:
    """A large floor with one thin 'chair' pole at a bearing from the origin looking along +x."""
    mb = MeshBuilder()
    mb.add_box((-2.0, -6.0, -0.05, 8.0, 6.0, 0.0), 0, 1)
    a = np.radians(bearing_deg)
    px, py = distance_m * np.cos(a), distance_m * np.sin(a)
    mb.add_box((px - 0.02, py - 0.02, 0.0, px + 0.02, py + 0.02, 2.0), 1, 5)
    tris, inst, mat, yaw = mb.arrays()
    ins = [Instance(1, "chair", (px, py), (0.04, 0.04, 2.0), 0.0, 0.0, 2.0, "pole")]
    return Scene("pole", tris, inst, mat, yaw, make_textures(1, 0), ins, CATS)
