"""The world: procedural houses, scenes (house / mesh / top-down map), simulators.

Public API:
    generate_house(seed, **options) -> House         (plmd_cli.world.layout; data in .house)
    scene_from_house(house) -> Scene, load_scene(path) -> Scene, generate_scene(seed) -> Scene
                                                     (plmd_cli.world.sources; Scene in .scene)
    EmbeddedSimulator(sensor, agent, segmentation, actuation_noise, pose_noise, seed)
    SegmentationNoise(...), render_goal_image(scene, instance_id, sensor, rng)
    HabitatSimulator (plmd_cli.world.habitat_adapter; needs habitat-sim)
"""

from plmd_cli.world.embedded import EmbeddedSimulator, render
from plmd_cli.world.goal_image import render_goal_image
from plmd_cli.world.house import House
from plmd_cli.world.layout import generate_house
from plmd_cli.world.scene import Instance, Scene
from plmd_cli.world.segmentation import SegmentationNoise
from plmd_cli.world.sources import generate_scene, load_scene, scene_from_house
from plmd_cli.world.types import Action, AgentSpec, Observation, Pose, SensorSpec, Simulator

__all__ = [
    "Action", "AgentSpec", "EmbeddedSimulator", "House", "Instance", "Observation", "Pose", "Scene",
    "SegmentationNoise", "SensorSpec", "Simulator", "generate_house", "generate_scene", "load_scene",
    "render", "render_goal_image", "scene_from_house",
]
