"""`iin`: the IEVE / Mod-IIN skeleton for Instance-ImageNav.

Explore with fbe (or prior, `--iin-explorer prior`) until the goal category shows up; then each
frame in which the category covers enough of the view is matched against the goal image
(plmd_cli.nav.matching). The matched pixels are projected into the map with depth. A strong match
confirms the instance (as evidence 2, and a medium match as 1: evidence 3 on one place makes it
the goal, which the robot approaches and STOPs at; one frame alone can be fooled). A medium match
sets a temporary goal on the matched pixels, to be approached and looked at again. A weak
match at close range counts against the object in view (its pixels projected into the map), and
`weak_views` such views reject it: masked, it is not visited again. Mapped blobs of the goal category that no match has confirmed are
approached (to within 1 m) to be checked; reaching one without a confirmation rejects it.
"""

from __future__ import annotations

import numpy as np

from plmd_cli.nav.matching import GoalMatcher
from plmd_cli.nav.projection import pixels_to_cells
from plmd_cli.nav.robot import APPROACH, GOAL, Target
from plmd_cli.nav.strategies.base import Strategy

LOOK_RADIUS_M = 1.0  # a candidate is checked from this close
CONFIRM_EVIDENCE = 3  # strong + medium frame, or three medium frames, on the same place
MAX_LOOKS = 6  # approaches of one place that may end unconfirmed before it is ruled out


class IinStrategy(Strategy):
    name = "iin"
    summary = ("IEVE / Mod-IIN skeleton (IIN): explores with fbe or prior; goal-category views are matched to the goal "
               "image (ORB + ratio test + colour check + RANSAC homography): strong confirms, medium approaches and "
               "re-checks, weak at close range rejects; matched pixels are projected with depth; approach and STOP.")
    limits = "No learned re-identification: handcrafted features, calibrated thresholds."
    tasks = ("iin",)

    def __init__(self, robot, team) -> None:
        super().__init__(robot, team)
        from plmd_cli.nav.strategies import make_strategy

        cfg = robot.config.iin
        self.cfg = cfg
        self.explorer = make_strategy(cfg.explorer, robot, team)
        self.matcher = GoalMatcher(robot.goal.image, robot.goal.image_mask, cfg)
        shape = robot.grid.shape
        self.evidence = np.zeros(shape, dtype=np.int16)  # per cell: +2 per strong frame, +1 per medium frame
        self.weak = np.zeros(shape, dtype=np.int16)  # per cell: close views with a weak match
        self.looks = np.zeros(shape, dtype=np.int16)  # per cell: approaches that ended unconfirmed
        self.approach: Target | None = None
        self.best_inliers = 0
        self.matches = 0

    def attach_belief(self, robot, assist) -> None:
        self.explorer.attach_belief(robot, assist)  # the belief steers the exploration

    def observe(self, robot, obs, t: int) -> None:
        cat = np.isin(obs.semantic, robot.goal_semantic) & (obs.depth > 0)
        if int(cat.sum()) < self.cfg.min_category_pixels:
            return
        m = self.matcher.match(obs.rgb, cat)
        self.matches += 1
        self.best_inliers = max(self.best_inliers, m.inliers)
        sensor, grid = robot.sim.sensor, robot.grid
        if m.inliers >= self.cfg.medium_inliers:
            # One frame can be fooled (a false-positive blob of the goal's category on a textured
            # surface, another instance's look-alike face): frames add up where their matches land.
            cells = pixels_to_cells(obs, m.pixels, sensor, grid)
            if len(cells):
                grown = np.zeros(grid.shape, dtype=bool)
                for r, c in cells:
                    grown[max(0, r - 4) : r + 5, max(0, c - 4) : c + 5] = True
                self.evidence[grown] += 2 if m.inliers >= self.cfg.strong_inliers else 1
                self.approach = Target(APPROACH, cells, LOOK_RADIUS_M / grid.metres_per_pixel, "image")
        elif m.inliers < self.cfg.weak_inliers and float(np.median(obs.depth[cat])) <= self.cfg.close_m:
            rr, cc = np.nonzero(cat)
            cells = pixels_to_cells(obs, np.stack([rr, cc], axis=1)[::7], sensor, grid)
            self.weak[cells[:, 0], cells[:, 1]] += 1
            # a place that ever matched well is not ruled out by weak views (another face of it)
            out = (self.weak[cells[:, 0], cells[:, 1]] >= self.cfg.weak_views) & (self.evidence[cells[:, 0], cells[:, 1]] == 0)
            robot.reject(cells[out])

    def located(self, robot, plan):
        conf = (self.evidence >= CONFIRM_EVIDENCE) & ~robot.rejected
        if conf.any():
            return Target(GOAL, np.argwhere(conf), robot.config.stop_radius_m / robot.grid.metres_per_pixel, "image")
        if self.approach is not None:
            return self.approach
        blob = robot.mapped_goal()  # a goal-category object no match has confirmed: go and look
        if blob is None:
            return None
        blob.kind, blob.radius_cells = APPROACH, LOOK_RADIUS_M / robot.grid.metres_per_pixel
        return blob

    def resolve(self, robot, target: Target, reached: bool) -> None:
        """An approach ended unconfirmed. Looking again from where the robot stands is what the
        next steps do (the approach is dropped); after MAX_LOOKS such ends the cells are ruled out,
        as they are at once when the robot cannot get there."""
        if target is self.approach:
            self.approach = None
        slack = LOOK_RADIUS_M / robot.grid.metres_per_pixel  # what the robot had in view from where it stands
        near = target.cells[np.hypot(*(target.cells - np.array(robot.cell)).T) <= target.radius_cells + slack]
        near = near if len(near) else target.cells
        self.looks[near[:, 0], near[:, 1]] += 1
        robot.reject(near if not reached else near[self.looks[near[:, 0], near[:, 1]] >= MAX_LOOKS])

    def exhausted(self, robot) -> bool:
        self.weak[:] = 0
        self.looks[:] = 0
        return super().exhausted(robot)

    def update(self, robot, plan, t: int) -> None:
        self.explorer.update(robot, plan, t)

    def current(self, robot):
        return self.explorer.current(robot)

    def finished(self, robot, plan, reached: bool) -> None:
        self.explorer.finished(robot, plan, reached)

    def forget(self, robot) -> None:
        self.explorer.forget(robot)
