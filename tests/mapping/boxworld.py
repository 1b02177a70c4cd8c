"""A tiny analytic ray caster for tests: a rectangular room with axis-aligned boxes.

Independent of plmd_cli.world on purpose, so the mapper is checked against geometry computed a
second, unrelated way. Depth is planar (along the optical axis) like habitat's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plmd_cli.world.types import Observation, Pose, SensorSpec


@dataclass(frozen=True)
class Box:
    x0: float
    y0: float
    x1: float
    y1: float
    z1: float  # top; bottom is the floor
    category: int  # -1 = plain obstacle


def render(pose: Pose, room: tuple[float, float, float, float], boxes: list[Box],
           sensor: SensorSpec = SensorSpec(), wall_height: float = 2.5) -> Observation:
    h, w = sensor.height, sensor.width
    f = sensor.focal_px
    cx, cy = (w - 1) / 2, (h - 1) / 2
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    fwd, left, up = np.ones_like(u), -(u - cx) / f, (cy - v) / f
    ce, se = math.cos(pose.elevation), math.sin(pose.elevation)
    fwd, up = fwd * ce - up * se, fwd * se + up * ce
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    dx, dy, dz = fwd * c - left * s, fwd * s + left * c, up
    ox, oy, oz = pose.x, pose.y, sensor.camera_height_m
    best = np.full((h, w), np.inf)
    sem = np.full((h, w), -1, dtype=np.int16)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dz < 0, -oz / dz, np.inf)
        best = np.minimum(best, t)
        xa, ya, xb, yb = room
        for plane, o, d in ((xa, ox, dx), (xb, ox, dx), (ya, oy, dy), (yb, oy, dy)):
            t = (plane - o) / d
            t = np.where((t > 0) & (oz + t * dz < wall_height), t, np.inf)
            best = np.minimum(best, t)
        for b in boxes:
            lo = np.stack([(b.x0 - ox) / dx, (b.y0 - oy) / dy, (0.0 - oz) / dz])
            hi = np.stack([(b.x1 - ox) / dx, (b.y1 - oy) / dy, (b.z1 - oz) / dz])
            tmin = np.nanmax(np.minimum(lo, hi), axis=0)
            tmax = np.nanmin(np.maximum(lo, hi), axis=0)
            hit = (tmax >= tmin) & (tmin > 0) & (tmin < best)
            best = np.where(hit, tmin, best)
            sem[hit] = b.category
    depth = np.where((best >= sensor.min_depth_m) & (best <= sensor.max_depth_m), best, 0.0)
    sem[depth == 0] = -1
    return Observation(
        rgb=np.zeros((h, w, 3), np.uint8), depth=depth.astype(np.float32), semantic=sem,
        instance=np.zeros((h, w), np.int32), pose=pose, true_pose=pose,
    )


class BoxSim:
    """Simulator protocol over `render`: discrete actions, disc-vs-box collisions."""

    def __init__(self, room, boxes, sensor: SensorSpec = SensorSpec(), agent=None):
        from plmd_cli.world.types import AgentSpec

        self.room, self.boxes, self.sensor = room, boxes, sensor
        self.agent = agent or AgentSpec()
        self.pose = None

    def _free(self, x: float, y: float) -> bool:
        r = self.agent.radius_m
        xa, ya, xb, yb = self.room
        if not (xa + r <= x <= xb - r and ya + r <= y <= yb - r):
            return False
        for b in self.boxes:
            if b.z1 < 0.2:  # low enough to step over in this toy world
                continue
            nx, ny = min(max(x, b.x0), b.x1), min(max(y, b.y0), b.y1)
            if (nx - x) ** 2 + (ny - y) ** 2 < r * r:
                return False
        return True

    def _obs(self, collided=False):
        o = render(self.pose, self.room, self.boxes, self.sensor)
        o.collided = collided
        return o

    def reset(self, scene, start: Pose):
        self.pose = start
        return self._obs()

    def step(self, action):
        from plmd_cli.world.types import Action

        a = Action(action)
        p = self.pose
        turn = math.radians(self.agent.turn_deg)
        if a == Action.TURN_LEFT:
            self.pose = Pose(p.x, p.y, p.heading + turn, p.elevation)
        elif a == Action.TURN_RIGHT:
            self.pose = Pose(p.x, p.y, p.heading - turn, p.elevation)
        elif a == Action.MOVE_FORWARD:
            nx = p.x + self.agent.forward_step_m * math.cos(p.heading)
            ny = p.y + self.agent.forward_step_m * math.sin(p.heading)
            if not self._free(nx, ny):
                return self._obs(collided=True)
            self.pose = Pose(nx, ny, p.heading, p.elevation)
        return self._obs()
