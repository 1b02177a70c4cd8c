"""Instance goal images for Instance-ImageNav: the view of one object from one of its view points."""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.embedded import render
from plmd_cli.world.types import Pose, SensorSpec


MIN_GAP_M = 0.6  # the goal camera stands at least this far from the object's box


def choose_goal_view(scene, instance_id: int, rng: np.random.Generator, candidates: int = 8,
                     sensor: SensorSpec = SensorSpec()):
    """(Pose, rgb, visible pixels) of the goal camera of an instance: of up to `candidates` random
    view points standing at least MIN_GAP_M from the object's box (all view points when none
    does), the one where the object covers the most pixels with a depth reading.

    Framed from afar, as habitat's IIN goal images are: the closest view points (0.2 m) cover the
    most pixels but lie inside the depth camera's 0.5 m blind range, and no view from an
    approaching agent resembles them.
    """
    ins = scene.instance(instance_id)
    half = max(ins.size[0], ins.size[1]) / 2
    far = [p for p in ins.view_points if np.hypot(p.x - ins.center_xy[0], p.y - ins.center_xy[1]) >= half + MIN_GAP_M]
    pool = far or ins.view_points
    if not pool:
        raise PlmdError(f"instance {instance_id} ({ins.category}) of scene {scene.name!r} has no view point; "
                        "pick an instance with view points.")
    picks = sorted(int(i) for i in rng.choice(len(pool), size=min(candidates, len(pool)), replace=False))
    best = None
    for k in picks:
        rgb, depth, _sem, inst = render(scene, pool[k], sensor)
        visible = int(((inst == ins.id) & (depth > 0)).sum())
        if best is None or visible > best[2]:
            best = (pool[k], rgb, visible)
    return best


def render_goal_image(scene, instance_id: int, sensor: SensorSpec = SensorSpec(), rng: np.random.Generator | None = None,
                      candidates: int = 8):
    """(rgb (H, W, 3) uint8, camera Pose, camera parameters dict) of choose_goal_view's camera."""
    rng = rng if rng is not None else np.random.default_rng(0)
    ins = scene.instance(instance_id)
    pose, rgb, visible = choose_goal_view(scene, instance_id, rng, candidates, sensor)
    params = {
        "width": sensor.width, "height": sensor.height, "hfov_deg": sensor.hfov_deg, "focal_px": sensor.focal_px,
        "cx": sensor.width / 2, "cy": sensor.height / 2,
        "position": [pose.x, pose.y, sensor.camera_height_m], "heading_rad": pose.heading,
        "elevation_rad": pose.elevation, "heading_deg": math.degrees(pose.heading),
        "instance_id": ins.id, "category": ins.category, "visible_pixels": visible,
    }
    return rgb, Pose(pose.x, pose.y, pose.heading, pose.elevation), params
