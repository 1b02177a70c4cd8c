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


def resolve_goal(episode: Episode, scene, palette: Palette, segmentation=None, seed: int = 0) -> Goal:
    k = palette.find_category(episode.object_category)
    if k is None:
        raise PlmdError(f"episode {episode.episode_id}: goal category {episode.object_category!r} is not in palette "
                        f"'{palette.name}' (nor among its aliases); use one of {', '.join(palette.categories)}.")
    if episode.task == "iin":
        ins = scene.instance(episode.goal_object_id)
        if ins.category is None or palette.find_category(ins.category) != k:
            raise PlmdError(f"episode {episode.episode_id}: instance {episode.goal_object_id} of scene {scene.name!r} is a "
                            f"{ins.category!r}, not a {episode.object_category!r}; fix goal_object_id.")
        instances = [ins]
    else:
        instances = [i for i in scene.instances if i.category is not None and palette.find_category(i.category) == k]
    instances = [i for i in instances if i.view_points]
    if not instances:
        raise PlmdError(f"episode {episode.episode_id}: scene {scene.name!r} has no {episode.object_category!r} that can be "
                        "seen from navigable floor; drop the episode or pick another goal.")
    vps = np.array([[p.x, p.y] for i in instances for p in i.view_points], dtype=np.float64)
    rows, cols = [], []
    for i in instances:
        r, c = scene._footprint_cells(i.id)
        rows.append(r)
        cols.append(c)
    goal = Goal(episode.object_category, palette.categories[k], k, [i.id for i in instances], vps,
                (np.concatenate(rows), np.concatenate(cols)))
    if episode.task == "iin":
        attach_goal_image(goal, episode, scene, palette, segmentation, seed)
    return goal


MIN_GOAL_CAMERA_GAP_M = 0.6  # the goal camera stands at least this far from the object's box


def choose_goal_camera(scene, instance_id: int, rng: np.random.Generator, candidates: int = 8,
                       sensor: SensorSpec = SensorSpec()) -> GoalCamera:
    """The goal camera of an IIN episode: of up to `candidates` random view points standing at
    least MIN_GOAL_CAMERA_GAP_M from the object, the one where the object covers the most pixels
    with a depth reading.

    Not plmd_cli.world.goal_image.render_goal_image, which maximises covered pixels over all view
    points and so picks close-ups from 0.2 m, nearer than the depth camera's 0.5 m minimum, that
    no view from the agent's approach resembles (habitat's IIN goal images are framed from afar)."""
    from plmd_cli.world.embedded import render

    ins = scene.instance(instance_id)
    half = max(ins.size[0], ins.size[1]) / 2
    far = [p for p in ins.view_points
           if np.hypot(p.x - ins.center_xy[0], p.y - ins.center_xy[1]) >= half + MIN_GOAL_CAMERA_GAP_M]
    pool = far or ins.view_points
    if not pool:
        raise PlmdError(f"instance {instance_id} ({ins.category}) of scene {scene.name!r} has no view point; "
                        "pick an instance with view points.")
    picks = sorted(int(i) for i in rng.choice(len(pool), size=min(candidates, len(pool)), replace=False))
    best, best_px = pool[picks[0]], -1
    for k in picks:
        _rgb, depth, _sem, inst = render(scene, pool[k], sensor)
        px = int(((inst == ins.id) & (depth > 0)).sum())
        if px > best_px:
            best, best_px = pool[k], px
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

