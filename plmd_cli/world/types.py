"""The simulator protocol every world implements (embedded ray-caster, habitat-sim adapter).

habitat-like and deliberately small: `reset(scene, start)` then `step(action)`; each returns an
Observation; `geodesic_distance(a_xy, b_xy)` is the shortest navigable path in metres (as
habitat-sim's), so navigation metrics such as SPL work on every world. Mapping, data collection and navigation consume only these types, so they run
unchanged on any world that implements them.

Frames: world x/y horizontal metres, z up (see plmd_cli.core.grid). Heading is radians,
0 = looking along +x, counter-clockwise positive (towards +y). Camera elevation is radians,
positive = looking up.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


class Action(str, enum.Enum):
    MOVE_FORWARD = "move_forward"
    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"
    LOOK_UP = "look_up"
    LOOK_DOWN = "look_down"
    STOP = "stop"


@dataclass(frozen=True)
class Pose:
    x: float
    y: float
    heading: float  # radians
    elevation: float = 0.0  # camera tilt, radians, positive looks up


@dataclass(frozen=True)
class SensorSpec:
    """RGB, depth and semantic cameras share one pinhole model (as in SemExp)."""

    width: int = 160
    height: int = 120
    hfov_deg: float = 79.0
    camera_height_m: float = 0.88
    min_depth_m: float = 0.5
    max_depth_m: float = 5.0

    @property
    def focal_px(self) -> float:
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)


@dataclass(frozen=True)
class AgentSpec:
    radius_m: float = 0.18
    forward_step_m: float = 0.25
    turn_deg: float = 30.0
    tilt_deg: float = 30.0
    max_tilt_deg: float = 30.0  # look_up/look_down saturate at +-this


@dataclass
class Observation:
    """One time step of sensor output.

    rgb:      (H, W, 3) uint8
    depth:    (H, W) float32 metres; 0 where there is no valid reading (nearer than
              min_depth, farther than max_depth, or no hit)
    semantic: (H, W) int16 category index into the scene's category list (the palette's
              category order); -1 = no category (walls, floor, uncategorised furniture)
    instance: (H, W) int32 object instance id; 0 = no object
    pose:     the pose the agent believes (odometry; equals true_pose without pose noise)
    true_pose: ground-truth pose, for evaluation only
    collided: the last action was blocked
    """

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray
    pose: Pose
    true_pose: Pose
    collided: bool = False
    info: dict = field(default_factory=dict)


@runtime_checkable
class Simulator(Protocol):
    sensor: SensorSpec
    agent: AgentSpec

    def reset(self, scene, start: Pose) -> Observation: ...

    def step(self, action: Action | str) -> Observation: ...

    def geodesic_distance(self, a_xy, b_xy) -> float:
        """Metres of the shortest navigable path from point a to point b, or to the nearest of
        several points b ((K, 2)); inf when none is reachable. Needs a scene (after reset)."""
        ...
