"""Instance goal images for Instance-ImageNav: the view of one object from one of its view points."""

from __future__ import annotations

import math

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.world.embedded import render
from plmd_cli.world.types import Pose, SensorSpec


def render_goal_image(scene, instance_id: int, sensor: SensorSpec = SensorSpec(), rng: np.random.Generator | None = None,
                      candidates: int = 8):
    """(rgb (H, W, 3) uint8, camera Pose, camera parameters dict).

    Renders up to `candidates` random view points of the instance and keeps the one where it
    covers the most pixels, so the goal image shows the object rather than a sliver of it.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    ins = scene.instance(instance_id)
    if not ins.view_points:
        raise PlmdError(f"instance {instance_id} ({ins.category}) of scene {scene.name!r} has no view point; pick an instance with view points.")
    picks = rng.choice(len(ins.view_points), size=min(candidates, len(ins.view_points)), replace=False)
    best = None
    for k in sorted(int(i) for i in picks):
        pose = ins.view_points[k]
        rgb, _depth, _sem, inst = render(scene, pose, sensor)
        visible = int((inst == ins.id).sum())
        if best is None or visible > best[0]:
            best = (visible, rgb, pose)
    visible, rgb, pose = best
    params = {
        "width": sensor.width, "height": sensor.height, "hfov_deg": sensor.hfov_deg, "focal_px": sensor.focal_px,
        "cx": sensor.width / 2, "cy": sensor.height / 2,
        "position": [pose.x, pose.y, sensor.camera_height_m], "heading_rad": pose.heading,
        "elevation_rad": pose.elevation, "heading_deg": math.degrees(pose.heading),
        "instance_id": ins.id, "category": ins.category, "visible_pixels": visible,
    }
    return rgb, Pose(pose.x, pose.y, pose.heading, pose.elevation), params
