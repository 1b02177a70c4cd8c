"""One navigating robot: its simulator, its own map, the shared GoalFollower, a strategy, and the
optional PLMD assist; `act(t)` decides one action.

Each step the robot takes the first long-term goal that exists, in this order:
1. the strategy's located goal (GOAL: the goal category on the robot's own map, an image match,
   the true map) or a closer look the strategy wants (APPROACH);
2. PLMD's goal candidate (CANDIDATE: the best cluster core of the completed map);
3. the strategy's exploration goal (EXPLORE: a frontier).
The follower walks there. A reached GOAL ends in STOP once the goal category is in view (with
verify_stop: the goal's cells next to it seen as the goal in two looks, more often than as
something else; seen as something else twice, they are ruled out; neither in four looks, the robot
tries another spot); an
unreachable GOAL is ruled out; a reached or unreachable target of the other kinds is handed back
to whoever set it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plmd_cli.labelmap import CATEGORY_BASE, OBSTACLE, UNKNOWN
from plmd_cli.mapping.disc import stamp_disc
from plmd_cli.mapping.follow import GoalFollower, Plan
from plmd_cli.mapping.mapper import SemanticMapper
from plmd_cli.mapping.planner import action_towards
from plmd_cli.nav.config import NavConfig
from plmd_cli.nav.goals import Goal, scene_category_index
from plmd_cli.world.types import Action, Observation, Pose

GOAL, APPROACH, CANDIDATE, EXPLORE = "goal", "approach", "candidate", "explore"
BAD_SPOT_RADIUS_M = 0.4  # around a spot from which the looks did not show the goal
VERIFY_SIGHTINGS, VERIFY_LOOKS = 2, 4  # STOP after 2 sightings; give the spot up after 4 looks
VERIFY_SLACK_CELLS = 3  # the goal's pixels may land this far off its mapped cells


@dataclass
class Target:
    kind: str
    cells: np.ndarray  # (K, 2) full-grid (row, col) cells of what to reach
    radius_cells: float = 0.0  # reaching any traversible cell this close to `cells` counts
    source: str = ""  # map | image | truth | plmd | frontier

    def points(self) -> list[tuple[int, int]]:
        """Cells that the planning window must contain (the corners of the cells' box)."""
        r0, c0 = self.cells.min(axis=0)
        r1, c1 = self.cells.max(axis=0)
        return [(int(r0), int(c0)), (int(r1), int(c1))]


def components(mask: np.ndarray, min_cells: int) -> np.ndarray:
    """The mask without its 8-connected pieces of fewer than `min_cells` cells."""
    from scipy import ndimage

    if not mask.any():
        return mask
    lab, _n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return sizes[lab] >= min_cells


class Robot:
    def __init__(self, index: int, sim, scene, start: Pose, goal: Goal, config: NavConfig, palette,
                 category_map: list[int], seed: int) -> None:
        self.index = index
        self.sim, self.scene, self.start, self.goal, self.config = sim, scene, start, goal, config
        self.palette = palette
        self.grid = scene.grid
        self.mapper = SemanticMapper(scene.grid, palette.n, sim.sensor, category_map, config.mapper)
        self.follower = GoalFollower(scene.grid, sim.agent, config.explore.follow_config(), seed)
        self.rejected = np.zeros(scene.grid.shape, dtype=bool)  # goal cells ruled out
        self.bad_spots = np.zeros(scene.grid.shape, dtype=bool)  # places the goal could not be seen from
        self.forgiven_at = -(10**9)  # step of the last second chance (Strategy.exhausted)
        self.goal_semantic = scene_category_index(scene, palette, goal.index)
        self.strategy = None  # set by the strategy factory
        self.assist = None  # a PlmdAssist, or None
        self.obs: Observation | None = None
        self.positions: list[tuple[float, float]] = []
        self.steps = 0
        self.stopped = False
        self.target: Target | None = None
        self.steps_by_kind: dict[str, int] = {}  # what the robot was heading for, step by step
        self._labels: np.ndarray | None = None
        self._verify = ((-1, -1), 0, 0, 0)  # (spot, looks, goal sightings, other sightings) before a STOP
        self._goal_steps = 0  # consecutive steps spent heading for a GOAL

    # ---- simulation -----------------------------------------------------------------------------
    def reset(self) -> None:
        self.obs = self.sim.reset(self.scene, self.start)
        self.mapper.reset(self.obs.pose)
        self.mapper.update(self.obs)
        self._labels = None
        self.positions = [(self.obs.true_pose.x, self.obs.true_pose.y)]

    def step(self, action: Action) -> None:
        self.steps += 1
        kind = self.target.kind if self.target is not None else "none"
        self._goal_steps = self._goal_steps + 1 if kind == GOAL else 0
        self.steps_by_kind[kind] = self.steps_by_kind.get(kind, 0) + 1
        if action == Action.STOP:
            self.stopped = True
            return
        self.obs = self.sim.step(action)
        self.mapper.update(self.obs)
        self._labels = None
        self.positions.append((self.obs.true_pose.x, self.obs.true_pose.y))

    @property
    def cell(self) -> tuple[int, int]:
        p = self.obs.pose
        return self.grid.world_to_cell(p.x, p.y)

    # ---- what the robot knows -----------------------------------------------------------------------
    def labels(self) -> np.ndarray:
        """The robot's own label grid (cached until the next observation)."""
        if self._labels is None:
            self._labels = self.mapper.labels()
        return self._labels

    def completed(self) -> np.ndarray | None:
        return None if self.assist is None else self.assist.completed

    def context_labels(self) -> np.ndarray:
        """What a scorer reads: the robot's map, with PLMD's completion in its unknown cells."""
        own = self.labels()
        done = self.completed()
        return own if done is None else np.where(own == UNKNOWN, done, own)

    def layers(self) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle, explored) the planner and the frontiers use."""
        custom = self.strategy.layers(self)
        if custom is not None:
            return custom
        done = self.completed()
        if done is not None and self.assist.config.image_replacement:
            merged = self.context_labels()
            return (merged == OBSTACLE) | (merged >= CATEGORY_BASE), merged != UNKNOWN
        return self.mapper.obstacle, self.mapper.explored

    def mapped_goal(self, source_map: np.ndarray | None = None) -> Target | None:
        """The goal category's trusted blobs on a map tensor (the robot's own by default)."""
        m = self.mapper.map_tensor if source_map is None else source_map
        mask = (m[self.goal.index] > 0.5) & ~self.rejected
        mask = components(mask, self.config.goal_min_cells)
        if not mask.any():
            return None
        return Target(GOAL, np.argwhere(mask), self._cells(self.config.stop_radius_m), "map")

    def reject(self, cells: np.ndarray, radius_m: float | None = None) -> None:
        rad = self._cells(self.config.reject_radius_m if radius_m is None else radius_m)
        for r, c in np.asarray(cells).reshape(-1, 2):
            stamp_disc(self.rejected, (int(r), int(c)), rad)

    def _cells(self, metres: float) -> float:
        return metres / self.grid.metres_per_pixel

    # ---- one decision ------------------------------------------------------------------------------
    def act(self, t: int) -> Action:
        self.strategy.observe(self, self.obs, t)
        action, stuck = self.follower.recover(self.obs)
        if stuck:
            self.strategy.forget(self)
        if action is not None:
            return action
        obstacle, explored = self.layers()
        points = self.target.points() if self.target is not None else []
        if self.assist is not None and self.assist.candidate is not None:
            points += self.assist.candidate.points()
        plan = self.follower.plan(self.obs.pose, obstacle, explored, points)
        located = self.strategy.located(self, plan)
        if self.assist is not None:
            self.assist.step(self, t, located is not None)
        updated = False
        for _attempt in range(3):
            target = self.strategy.located(self, plan) if _attempt else located
            if target is None and self.assist is not None:
                target = self.assist.candidate
            if target is None:
                if not updated:
                    self.strategy.update(self, plan, t)
                    updated = True
                target = self.strategy.current(self)
            self.target = target
            if target is None:
                if self.strategy.exhausted(self):
                    continue
                return self.follower.remember(Action.TURN_LEFT)  # nothing to go to: look around
            if target.kind == GOAL and self._chase(target):
                continue
            avoid = self.bad_spots if target.kind == GOAL else None
            mask = plan.area_goal(target.cells, target.radius_cells, avoid)
            if mask is None and plan.local(tuple(target.cells[0])) is None:  # outside the window: plan it in
                plan = self.follower.plan(self.obs.pose, obstacle, explored, points + target.points())
                mask = plan.area_goal(target.cells, target.radius_cells, avoid)
            if mask is not None:
                action, reached = self.follower.towards(plan, mask)
                if action is not None:
                    return action
            else:
                reached = False
            if reached and target.kind == GOAL:
                action = self._stop_or_look(target)
                if action is not None:
                    return action
                continue
            self._hand_back(plan, target, reached)
        return self.follower.remember(Action.TURN_LEFT)

    def _chase(self, target: Target) -> bool:
        """Past goal_max_steps in a row spent on goals, the goals on the map are ruled out (True):
        a blob that keeps growing from fresh mislabellings is never settled by looking at it one
        spot at a time."""
        if self._goal_steps < self.config.goal_max_steps:
            return False
        self.reject(target.cells)
        self._goal_steps = 0
        return True

    def _hand_back(self, plan: Plan, target: Target, reached: bool) -> None:
        if target.kind == EXPLORE:
            self.strategy.finished(self, plan, reached)
        elif target.kind == CANDIDATE:
            self.assist.resolve(self, target)
        elif target.kind == APPROACH:
            self.strategy.resolve(self, target, reached)
        else:  # a goal that cannot be reached from here
            self.reject(target.cells, 0.0)

    def _look_at(self, cells: np.ndarray) -> tuple[int, int]:
        """(goal-category pixels, pixels of another category) of the current frame that land on
        `cells` (grown by VERIFY_SLACK_CELLS for mapping error). Floor, walls and uncategorised
        things count as neither: they are around every object."""
        from scipy import ndimage

        from plmd_cli.nav.projection import frame_cells

        rows, cols, idx = frame_cells(self.obs, self.sim.sensor, self.grid)
        r0, c0 = cells.min(axis=0) - VERIFY_SLACK_CELLS
        r1, c1 = cells.max(axis=0) + VERIFY_SLACK_CELLS + 1
        box = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        box[cells[:, 0] - r0, cells[:, 1] - c0] = True
        box = ndimage.binary_dilation(box, iterations=VERIFY_SLACK_CELLS)
        inside = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
        on = np.zeros(rows.shape, dtype=bool)
        on[inside] = box[rows[inside] - r0, cols[inside] - c0]
        sem = self.obs.semantic.reshape(-1)[idx[on]]
        goal = np.isin(sem, self.goal_semantic)
        return int(goal.sum()), int(((sem >= 0) & ~goal).sum())

    def _stop_or_look(self, target: Target) -> Action | None:
        """STOP once the goal's cells next to the robot have been seen as the goal category in two
        looks from this spot, more than as anything else (at once, without verify_stop). One look
        is not enough: the segmenter mislabels a whole object in about one frame in twelve (a sink
        as a toilet, a chair of a dining set as a sofa), and that is how a false goal gets onto the
        map. Two looks that see the cells as something else rule them out (a mislabelling); four
        looks without either mark this spot as useless (a wall in the way), so the follower tries
        another side, and the goal is ruled out when no side is left."""
        if not self.config.verify_stop or target.source == "truth":
            return self.follower.remember(Action.STOP)
        near = target.cells[np.hypot(*(target.cells - np.array(self.cell)).T) <= target.radius_cells + self._cells(0.5)]
        spot, looks, seen, other = self._verify
        if spot != self.cell:
            looks, seen, other = 0, 0, 0
        goal_px, other_px = self._look_at(near) if near.size else (0, 0)
        least = self.config.verify_min_pixels
        looks += 1
        seen += int(goal_px >= least and goal_px >= other_px)
        other += int(other_px >= 2 * least and other_px > goal_px)
        self._verify = (self.cell, looks, seen, other)
        if seen >= VERIFY_SIGHTINGS and seen > other:
            return self.follower.remember(Action.STOP)
        if other >= VERIFY_SIGHTINGS:
            self.reject(near if near.size else target.cells)
            self._verify = ((-1, -1), 0, 0, 0)
            return None
        if looks >= VERIFY_LOOKS or near.size == 0:
            stamp_disc(self.bad_spots, self.cell, int(round(self._cells(BAD_SPOT_RADIUS_M))))
            self._verify = ((-1, -1), 0, 0, 0)
            return None
        # look again from a slightly different heading: face the goal, or turn a little off it
        aim = near[np.argmin(np.hypot(*(near - np.array(self.cell)).T))]
        r, c = self.cell
        a = action_towards((r, c), self.obs.pose.heading, (float(aim[0]), float(aim[1])), self.sim.agent.turn_deg)
        return self.follower.remember(Action.TURN_LEFT if a == Action.MOVE_FORWARD else a)
