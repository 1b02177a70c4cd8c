"""`oracle-map`: plans on the scene's true label map, the paper's "GT label maps" upper bound."""

from __future__ import annotations

import numpy as np

from plmd_cli.nav.robot import GOAL, Target
from plmd_cli.nav.strategies.base import Strategy


class OracleMapStrategy(Strategy):
    name = "oracle-map"
    summary = ("Upper bound: the goal's true cells and the true obstacles (the scene's top-down map) are known from "
               "the first step; the robot walks the planner's shortest path to the nearest view point and STOPs.")
    limits = "Not a navigation method: it reads the answer. It bounds what a perfect map completion could give."

    def __init__(self, robot, team) -> None:
        super().__init__(robot, team)
        scene = robot.scene
        self._obstacle = scene.obstacle | ~scene.floor  # body-height obstacles and everything off the floor
        self._explored = np.ones(scene.grid.shape, dtype=bool)
        # The goal's view points themselves: the places from which success is counted.
        vp = robot.goal.view_points
        rows, cols = robot.grid.world_to_cell(vp[:, 0], vp[:, 1])
        self._goal = Target(GOAL, np.stack([rows, cols], axis=1), 0.0, "truth")

    def located(self, robot, plan):
        return self._goal

    def layers(self, robot):
        return self._obstacle, self._explored
