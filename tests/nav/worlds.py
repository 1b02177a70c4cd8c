"""Tiny hand-built scenes for the navigation tests: a walled room (optionally split by a wall with
a door) and a few objects, meshed with the world's own MeshBuilder, so the simulator, the mapper
and the view points all run for real, in well under a second."""

from __future__ import annotations

import math

from plmd_cli.labelmap import load_palette
from plmd_cli.nav.episodes import Episode
from plmd_cli.world.mesh import STRUCTURE_MATERIALS, MeshBuilder, make_textures
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.types import Pose

WALL = STRUCTURE_MATERIALS.index("wall")
FLOOR = STRUCTURE_MATERIALS.index("floor_wood")


def room_scene(width: float = 5.0, depth: float = 3.0, objects=(("chair", 4.3, 1.5),), split_at: float | None = None,
               door=(1.0, 2.0), name: str = "test-room") -> Scene:
    """A width x depth room from (0, 0), 2.5 m walls; `objects` are (category, x, y) boxes of
    0.5 x 0.5 x 0.9 m; `split_at` puts a wall across x = split_at with a door over y in `door`."""
    mb = MeshBuilder()
    t, h = 0.1, 2.5
    mb.add_box((-t, -t, -0.05, width + t, depth + t, 0.0), 0, FLOOR)
    for box in ((-t, -t, 0, width + t, 0, h), (-t, depth, 0, width + t, depth + t, h),
                (-t, 0, 0, 0, depth, h), (width, 0, 0, width + t, depth, h)):
        mb.add_box(box, 0, WALL)
    if split_at is not None:
        mb.add_box((split_at - t / 2, 0, 0, split_at + t / 2, door[0], h), 0, WALL)
        mb.add_box((split_at - t / 2, door[1], 0, split_at + t / 2, depth, h), 0, WALL)
    instances = []
    for k, (category, x, y) in enumerate(objects, start=1):
        mb.add_box((x - 0.25, y - 0.25, 0.0, x + 0.25, y + 0.25, 0.9), k, len(STRUCTURE_MATERIALS) + k - 1)
        instances.append(Instance(k, category, (x, y), (0.5, 0.5, 0.9), 0.0, 0.0, 0.9, category))
    tris, inst, mat, yaw = mb.arrays()
    return Scene(name, tris, inst, mat, yaw, make_textures(len(instances), 0), instances,
                 list(load_palette("plmd").categories))


def episode(task: str = "on", category: str = "chair", starts=((0.6, 1.5, math.pi),), episode_id: str = "0",
            scene_id: str = "test-room", goal_object_id: int | None = None) -> Episode:
    return Episode(episode_id, scene_id, task, category, tuple(Pose(x, y, hd) for x, y, hd in starts),
                   goal_object_id=goal_object_id, goal_image_id=0 if task == "iin" else None)
