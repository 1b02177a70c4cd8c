"""What every strategy is: a chooser of long-term goals for one robot (the Robot walks there).

A strategy answers five questions each step, all optional but `current`:
- observe(robot, obs, t): look at the new frame (image matching, for example);
- located(robot, plan): is the goal (or something worth a closer look) known? default: the goal
  category's trusted blobs on the robot's own map, as every ObjectNav strategy heads for them;
- update(robot, plan, t) then current(robot): the exploration goal (a frontier);
- finished / resolve / forget: the follower reached or gave up a target, or the robot got stuck;
- layers(robot): the (obstacle, explored) maps to plan on, when not the robot's own;
- exhausted(robot): nothing is left to go to; may forgive earlier rejections.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from plmd_cli.mapping.explore import FrontierGoals
from plmd_cli.nav.robot import EXPLORE, Target

FORGIVE_EVERY = 50  # steps between second chances for places ruled out


class Strategy:
    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""  # what it is
    limits: ClassVar[str] = ""  # what it is not
    tasks: ClassVar[tuple[str, ...]] = ("on", "iin", "mron")

    def __init__(self, robot, team) -> None:
        self.team = team

    def observe(self, robot, obs, t: int) -> None:
        return None

    def located(self, robot, plan) -> Target | None:
        return robot.mapped_goal()

    def update(self, robot, plan, t: int) -> None:
        return None

    def current(self, robot) -> Target | None:
        return None

    def finished(self, robot, plan, reached: bool) -> None:
        return None

    def resolve(self, robot, target: Target, reached: bool) -> None:
        robot.reject(target.cells)

    def forget(self, robot) -> None:
        return None

    def layers(self, robot):
        return None

    def attach_belief(self, robot, assist) -> None:
        """The PLMD assist steers by frontier values (AssistConfig.goal frontier / blend): let the
        strategy's frontier choice read them. Strategies without frontiers ignore it."""
        return None

    def exhausted(self, robot) -> bool:
        """Nothing is left to go to: give the places ruled out a second chance (True if there
        were any), at most every FORGIVE_EVERY steps. A look can be wrong, and turning on the spot
        until the budget ends is worse."""
        if robot.steps - robot.forgiven_at < FORGIVE_EVERY or not (robot.rejected.any() or robot.bad_spots.any()):
            return False
        robot.forgiven_at = robot.steps
        robot.rejected[:] = False
        robot.bad_spots[:] = False
        return True


class FrontierStrategy(Strategy):
    """Exploration by a FrontierGoals chooser (FBE's, or a subclass with another `choose`)."""

    goals_class: ClassVar[type] = FrontierGoals

    def __init__(self, robot, team, explore_config=None) -> None:
        super().__init__(robot, team)
        cfg = explore_config or robot.config.explore
        self.goals = self.make_goals(robot, cfg)

    def make_goals(self, robot, cfg):
        return self.goals_class(robot.grid, robot.follower.planner, robot.sim.agent, cfg)

    def attach_belief(self, robot, assist) -> None:
        # FBE has no score of its own to blend with: blend and frontier both take the belief's choice.
        self.goals.advisor = lambda plan, front: assist.choose_frontier(robot, plan, front, self.goals.planner)

    def update(self, robot, plan, t: int) -> None:
        self.goals.update(plan)

    def current(self, robot) -> Target | None:
        g = self.goals.goal
        return None if g is None else Target(EXPLORE, np.array([g]), 0.0, "frontier")

    def finished(self, robot, plan, reached: bool) -> None:
        self.goals.finished(plan, reached)

    def forget(self, robot) -> None:
        self.goals.forget()
