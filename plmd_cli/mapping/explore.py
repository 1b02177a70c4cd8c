"""Frontier-based exploration (FBE, Yamauchi 1997) on the semantic mapper's map.

FBE is goal choice plus goal following. The choice (`FrontierGoals`): every `replan_every`
steps (or when the goal is reached or becomes unreachable) the long-term goal becomes the
frontier cell with the smallest geodesic distance from the agent, ignoring cells closer than
`min_goal_distance_m`: the ring of floor right around the agent is below the camera's view and
fills in as soon as the agent moves, so chasing it wastes steps. The following (the shared
`GoalFollower` of plmd_cli.mapping.follow): the FMM planner walks towards the goal one short-term
goal at a time, bumps are written into a collision map the planner treats as obstacles, and
repeated bumps trigger a short random turn. `FrontierExplorer` puts the two together for
`plmd collect`; navigation strategies reuse both halves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.mapping.disc import stamp_disc
from plmd_cli.mapping.follow import FollowConfig, GoalFollower, Plan
from plmd_cli.mapping.frontier import fill_small_holes, frontier_mask
from plmd_cli.mapping.mapper import SemanticMapper
from plmd_cli.mapping.planner import FMMPlanner, PlannerConfig
from plmd_cli.world.types import Action, AgentSpec, Observation


@dataclass(frozen=True)
class ExploreConfig:
    # The field names are part of every dataset's recorded config: renaming one changes
    # collect's bytes (and makes `plmd collect` refuse to resume older folders).
    replan_every: int = 10
    min_goal_distance_m: float = 1.0
    min_frontier_size: int = 3
    turn_cost_weight: float = 1.0
    revisit_penalty_cells: float = 20.0  # extra cost (1 m of walking) per earlier goal within revisit_radius_m
    revisit_radius_m: float = 1.0
    gain_weight: float = 0.0  # cost cells per unknown cell near the frontier; off: no gain measured over 6 houses
    gain_radius_m: float = 1.0
    walking_tolerance: float = 0.5  # x turn_deg: heading error accepted before turning while walking (0.5 = SemExp)
    max_goal_steps: int = 80  # give up on a goal not reached in this many steps
    retire_radius_m: float = 0.75
    max_hole_cells: int = 150  # enclosed unknown pockets up to 150 cells (0.375 m^2: behind or under furniture) are not frontiers
    collision_half_width_cells: int = 2  # half width of the blocked patch written in front of a bump
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        if self.replan_every < 1 or self.max_goal_steps < 1 or self.min_frontier_size < 1:
            raise PlmdError("replan_every, max_goal_steps and min_frontier_size must be at least 1.")
        if min(self.min_goal_distance_m, self.revisit_radius_m, self.retire_radius_m, self.gain_radius_m) < 0:
            raise PlmdError("exploration distances (min_goal_distance_m, revisit/retire/gain radii) must be >= 0.")

    def follow_config(self) -> FollowConfig:
        return FollowConfig(walking_tolerance=self.walking_tolerance,
                            collision_half_width_cells=self.collision_half_width_cells, planner=self.planner)


class FrontierGoals:
    """FBE's goal choice: the nearest sizeable frontier cell, kept until reached, seen or stale."""

    def __init__(self, grid: GridSpec, planner: FMMPlanner, agent: AgentSpec | None = None,
                 config: ExploreConfig | None = None) -> None:
        self.grid = grid
        self.planner = planner
        self.agent = agent or AgentSpec()
        self.config = config or ExploreConfig()
        self.retired = np.zeros(grid.shape, dtype=bool)  # frontier cells not to chase again
        self.goal_history = np.zeros(grid.shape, dtype=np.float32)  # goals chosen near each cell
        self.goal: tuple[int, int] | None = None
        # advisor(plan, frontier mask) -> a cell or None: a choice that overrides `choose` when it
        # has one (the PLMD plug-in's belief); with one, the goal is re-chosen at every replan.
        self.advisor = None
        self._goal_age = 0
        self._since_plan = 0

    def reset(self) -> None:
        self.retired[:] = False
        self.goal_history[:] = 0.0
        self.goal = None
        self._goal_age = 0
        self._since_plan = 0

    # ---- the per-step update and the follower's reports ----------------------------------------
    def update(self, plan: Plan) -> None:
        """Once per step, before following: drop stale goals, replan every `replan_every` steps."""
        self._since_plan += 1
        self._goal_age += 1
        if self.goal is not None and self._goal_age > self.config.max_goal_steps:
            self.retire(self.config.retire_radius_m)  # taking too long: try elsewhere
        if self.goal is not None and not self._still_frontier(plan.full_explored, plan.full_obstacle):
            self.goal = None  # its unknown neighbours were seen: the frontier moved on
        if self.goal is None or self._since_plan >= self.config.replan_every:
            self._since_plan = 0
            front = self.frontier_cells(plan)
            advised = self.advisor(plan, front) if self.advisor is not None else None
            if advised is not None:
                self.set_goal(advised)
                return
            keep = False
            if self.goal is not None:
                loc = plan.local(self.goal)
                keep = loc is not None and bool(front[loc])
            if not keep:
                self.set_goal(self.choose(plan, front))

    def finished(self, plan: Plan, reached: bool) -> None:
        """The follower reached the goal or found it unreachable: retire it and choose anew at once.

        Reached: the unknown beside it sits in the camera's blind zone right now and is seen later
        from further away, so retire the whole neighbourhood. Unreachable: retire just the cell."""
        self.retire(self.config.retire_radius_m if reached else 0.0)
        self.set_goal(self.pick(plan, self.frontier_cells(plan)))
        self._since_plan = 0

    def forget(self) -> None:
        """The agent got stuck and turned away: choose afresh next step (nothing is retired)."""
        self.goal = None

    def set_goal(self, goal: tuple[int, int] | None) -> None:
        if goal != self.goal:
            self._goal_age = 0
            if goal is not None:
                stamp_disc(self.goal_history, goal, self._cells(self.config.revisit_radius_m), 1.0, add=True)
        self.goal = goal

    def retire(self, radius_m: float) -> None:
        if self.goal is None:
            return
        stamp_disc(self.retired, self.goal, self._cells(radius_m))
        self.goal = None
        self._goal_age = 0

    def _cells(self, metres: float) -> int:
        return int(round(metres / self.grid.metres_per_pixel))

    # ---- frontiers and the choice ---------------------------------------------------------------
    def frontier_cells(self, plan: Plan) -> np.ndarray:
        """Window mask of reachable-looking frontier cells in pieces of >= min_frontier_size cells."""
        front = frontier_mask(plan.explored, plan.obstacle, self.config.max_hole_cells) & plan.traversible
        front &= ~plan.window.crop(self.retired)
        if self.config.min_frontier_size > 1:
            from scipy import ndimage

            lab, n = ndimage.label(front, structure=np.ones((3, 3), dtype=bool))
            if n:
                sizes = np.bincount(lab.ravel())
                sizes[0] = 0
                front = sizes[lab] >= self.config.min_frontier_size
        return front

    def _still_frontier(self, explored: np.ndarray, obstacle: np.ndarray) -> bool:
        r, c = self.goal
        if obstacle[r, c]:
            return False
        nb = explored[max(0, r - 1) : r + 2, max(0, c - 1) : c + 2]
        return not nb.all()

    def pick(self, plan: Plan, front: np.ndarray) -> tuple[int, int] | None:
        """The advisor's choice where it has one, else `choose`'s."""
        advised = self.advisor(plan, front) if self.advisor is not None else None
        return advised if advised is not None else self.choose(plan, front)

    def choose(self, plan: Plan, front: np.ndarray) -> tuple[int, int] | None:
        """The cheapest frontier cell (full-grid coordinates), or None when there is none."""
        if not front.any():
            return None
        src = np.zeros(plan.traversible.shape, dtype=bool)
        src[plan.agent_rc] = True
        dist = self.planner.distance_to(plan.traversible, src)
        d = np.where(front, dist, np.inf)
        if not np.isfinite(d).any():
            return None
        a_rc = plan.agent_rc
        min_cells = self.config.min_goal_distance_m / self.grid.metres_per_pixel
        # Turning costs steps too: add the turns needed to face the goal, in forward-step units,
        # so that of two similar frontiers the one ahead wins and the agent does not flip-flop.
        rows, cols = np.indices(d.shape)
        rel = np.arctan2(rows - a_rc[0], cols - a_rc[1]) - plan.pose.heading
        rel = np.abs((rel + np.pi) % (2 * np.pi) - np.pi)
        turn_cells = rel / math.radians(self.agent.turn_deg) * self.config.planner.step_cells
        cost = d + self.config.turn_cost_weight * turn_cells
        # FBE's classic failure is ping-pong between two frontiers that never resolve; every goal
        # already chosen nearby makes a cell dearer, so the agent moves on to new ground.
        cost = cost + self.config.revisit_penalty_cells * plan.window.crop(self.goal_history)
        if self.config.gain_weight > 0:
            # Information gain: unknown cells in a box around the frontier cell. A doorway into an
            # unseen room beats a sliver of unknown behind a sofa at the same distance.
            from scipy import ndimage

            k = 2 * int(round(self.config.gain_radius_m / self.grid.metres_per_pixel)) + 1
            unknown = ~fill_small_holes(plan.explored, self.config.max_hole_cells)
            gain = ndimage.uniform_filter(unknown.astype(np.float32), size=k, mode="constant") * (k * k)
            cost = cost - self.config.gain_weight * gain
        far = np.where(d >= min_cells, cost, np.inf)
        pick = far if np.isfinite(far).any() else cost
        k = int(np.argmin(pick))
        r, c = divmod(k, pick.shape[1])
        return plan.full((r, c))


class FrontierExplorer:
    """FBE: FrontierGoals choosing, a GoalFollower walking. Call `act(obs)` after `mapper.update(obs)`."""

    def __init__(self, mapper: SemanticMapper, agent: AgentSpec | None = None,
                 config: ExploreConfig | None = None, seed: int = 0) -> None:
        self.mapper = mapper
        self.agent = agent or AgentSpec()
        self.config = config or ExploreConfig()
        self.follower = GoalFollower(mapper.grid, self.agent, self.config.follow_config(), seed)
        self.goals = FrontierGoals(mapper.grid, self.follower.planner, self.agent, self.config)

    @property
    def goal(self) -> tuple[int, int] | None:
        return self.goals.goal

    @property
    def blocked(self) -> np.ndarray:
        return self.follower.blocked

    def reset(self) -> None:
        self.follower.reset()
        self.goals.reset()

    def act(self, obs: Observation) -> Action:
        action, stuck = self.follower.recover(obs)
        if stuck:
            self.goals.forget()
        if action is not None:
            return action
        goal = self.goals.goal
        plan = self.follower.plan(obs.pose, self.mapper.obstacle, self.mapper.explored, [goal] if goal else [])
        self.goals.update(plan)
        for _attempt in range(3):
            if self.goals.goal is None:
                return self.follower.remember(Action.TURN_LEFT)  # nothing known to explore: look around
            mask = plan.cell_goal(self.goals.goal)
            if mask is None:
                self.goals.retire(0.0)
                continue
            action, reached = self.follower.towards(plan, mask)
            if action is not None:
                return action
            self.goals.finished(plan, reached)
        return self.follower.remember(Action.TURN_LEFT)


def explored_fraction(mapper: SemanticMapper, navigable: np.ndarray) -> float:
    """Share of the scene's navigable cells that the map has explored (same grid)."""
    nav = np.asarray(navigable, dtype=bool)
    total = int(nav.sum())
    return float((mapper.explored & nav).sum() / total) if total else 0.0


def run_exploration(sim, scene, start, steps: int, mapper: SemanticMapper,
                    explorer: FrontierExplorer,
                    on_step: Callable[[int, SemanticMapper, Observation], None] | None = None) -> Observation:
    """Reset, then `steps` FBE actions; `on_step(t, mapper, obs)` after each map update (t = 1..steps)."""
    obs = sim.reset(scene, start)
    mapper.reset(obs.pose)
    explorer.reset()
    mapper.update(obs)
    for t in range(1, steps + 1):
        action = explorer.act(obs)
        obs = sim.step(action)
        mapper.update(obs)
        if on_step is not None:
            on_step(t, mapper, obs)
    return obs
