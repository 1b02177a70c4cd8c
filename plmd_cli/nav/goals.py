"""What an episode asks for, resolved against its scene: the goal category, its instances, their
view points (for success and distance_to_goal) and, for Instance-ImageNav, the goal image.

habitat's rule: a goal's view points are the navigable positions within 1.0 m of the object
from which it can be seen (plmd_cli.world.scene computes them); an episode succeeds when the
agent STOPs within `success_distance_m` of one of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import CATEGORY_BASE, Palette
from plmd_cli.nav.episodes import Episode, GoalCamera
from plmd_cli.world.types import SensorSpec


@dataclass
class Goal:
    name: str  # the episode's category name (an HM3D name such as tv_monitor)
    category: str  # the palette's category
    index: int  # 0-based palette category index (the map's semantic channel)
    instance_ids: list[int]
    view_points: np.ndarray  # (K, 2) world x, y
    cells: tuple[np.ndarray, np.ndarray]  # (rows, cols) the goal objects cover on the scene grid
    image: np.ndarray | None = None  # IIN: (H, W, 3) uint8 goal image
    image_mask: np.ndarray | None = None  # IIN: pixels the agent's segmentation gives the goal category
    camera: GoalCamera | None = None

    @property
    def label(self) -> int:
        return CATEGORY_BASE + self.index


def scene_category_index(scene, palette: Palette, palette_index: int) -> list[int]:
    """Scene category indices (what Observation.semantic holds) that mean palette category k."""
    return [i for i, name in enumerate(scene.categories) if palette.find_category(name) == palette_index]


class UnservableEpisode(PlmdError):
    """The episode asks for a goal its scene cannot serve (a scene built from a top-down map may
    not see a goal that the episode file's original scene did). The run skips it and says so."""


def resolve_goal(episode: Episode, scene, palette: Palette, segmentation=None, seed: int = 0) -> Goal:
    k = palette.find_category(episode.object_category)
    if k is None:
        raise UnservableEpisode(f"episode {episode.episode_id}: goal category {episode.object_category!r} is not in palette "
                        f"'{palette.name}' (nor among its aliases); use one of {', '.join(palette.categories)}.")
    if episode.task == "iin":
        try:
            ins = scene.instance(episode.goal_object_id)
        except PlmdError as e:
            raise UnservableEpisode(f"episode {episode.episode_id}: {e}") from None
        if ins.category is None or palette.find_category(ins.category) != k:
            raise UnservableEpisode(f"episode {episode.episode_id}: instance {episode.goal_object_id} of scene {scene.name!r} is a "
                            f"{ins.category!r}, not a {episode.object_category!r}; fix goal_object_id.")
        instances = [ins]
    else:
        instances = [i for i in scene.instances if i.category is not None and palette.find_category(i.category) == k]
    instances = [i for i in instances if i.view_points]
    if not instances:
        raise UnservableEpisode(f"episode {episode.episode_id}: scene {scene.name!r} has no {episode.object_category!r} that can be "
                        "seen from navigable floor; drop the episode or pick another goal.")
    vps = np.array([[p.x, p.y] for i in instances for p in i.view_points], dtype=np.float64)
    rows, cols = [], []
    for i in instances:
        r, c = scene.footprint_cells(i.id)
        rows.append(r)
        cols.append(c)
    goal = Goal(episode.object_category, palette.categories[k], k, [i.id for i in instances], vps,
                (np.concatenate(rows), np.concatenate(cols)))
    if episode.task == "iin":
        attach_goal_image(goal, episode, scene, palette, segmentation, seed)
    return goal


def choose_goal_camera(scene, instance_id: int, rng: np.random.Generator, candidates: int = 8,
                       sensor: SensorSpec = SensorSpec()) -> GoalCamera:
    """The goal camera of an IIN episode (plmd_cli.world.goal_image.choose_goal_view)."""
    from plmd_cli.world.goal_image import choose_goal_view

    best, _rgb, _visible = choose_goal_view(scene, instance_id, rng, candidates, sensor)
    return GoalCamera(best.x, best.y, best.heading, best.elevation, sensor.hfov_deg, sensor.width, sensor.height)


def attach_goal_image(goal: Goal, episode: Episode, scene, palette: Palette, segmentation=None, seed: int = 0) -> None:
    """Render the goal image from the episode's goal camera (or a chosen one) and the goal-category
    pixels the agent's own segmentation finds in it."""
    from plmd_cli.world.embedded import render

    rng = np.random.default_rng([seed, 7])
    cam = episode.goal_camera
    if cam is None:
        cam = choose_goal_camera(scene, goal.instance_ids[0], rng)
    sensor = SensorSpec(width=cam.width, height=cam.height, hfov_deg=cam.hfov_deg)
    rgb, _depth, sem, inst = render(scene, cam.pose, sensor)
    if segmentation is not None:
        sem = segmentation.apply(sem, inst, scene, rng)
    wanted = scene_category_index(scene, palette, goal.index)
    goal.image, goal.camera = rgb, cam
    goal.image_mask = np.isin(sem, wanted)

