"""Goal following: from a long-term goal to one action, the half of FBE that every strategy shares.

A strategy (FBE's nearest frontier, a scored frontier, a goal object, a PLMD goal candidate)
only says *where* to go, as goal cells on the map grid. The GoalFollower turns that into actions:
it plans with the FMM planner on the known part of the map, walks towards a short-term goal on
SemExp's 5-cell ring, remembers bumps as blocked cells, turns away at random after repeated bumps,
and says when the goal is reached (the caller decides whether that means STOP) or cannot be
reached from here.

Per step the caller does, in this order:
    action, stuck = follower.recover(obs)          # collision bookkeeping; a recovery turn, if any
    plan = follower.plan(pose, obstacle, explored, points_of_interest)
    action, reached = follower.towards(plan, plan.goal_mask(...))   # None: reached or unreachable
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.mapping.planner import (
    FMMPlanner,
    PlannerConfig,
    Window,
    action_towards,
    geodesic_distance,
    known_window,
)
from plmd_cli.world.types import Action, AgentSpec, Observation, Pose


@dataclass(frozen=True)
class FollowConfig:
    walking_tolerance: float = 0.5  # x turn_deg: heading error accepted before turning while walking (0.5 = SemExp)
    collision_half_width_cells: int = 2  # half width of the blocked patch written in front of a bump
    bumps_before_recovery: int = 3  # consecutive bumps that trigger a random turn-away
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        if not 0.0 < self.walking_tolerance <= 2.0:
            raise PlmdError(f"walking_tolerance must lie in (0, 2] turns (got {self.walking_tolerance}).")
        if self.collision_half_width_cells < 0 or self.bumps_before_recovery < 1:
            raise PlmdError("collision_half_width_cells must be >= 0 and bumps_before_recovery >= 1.")


@dataclass
class Plan:
    """One step's planning context on a window of the map grid (arrays are window crops)."""

    window: Window
    traversible: np.ndarray
    agent_rc: tuple[int, int]  # in window coordinates
    explored: np.ndarray
    obstacle: np.ndarray
    pose: Pose
    full_explored: np.ndarray  # the whole-grid layers the window was cut from
    full_obstacle: np.ndarray

    def local(self, rc: tuple[int, int]) -> tuple[int, int] | None:
        """Window coordinates of a full-grid cell, or None when it lies outside the window."""
        r, c = rc[0] - self.window.r0, rc[1] - self.window.c0
        h, w = self.traversible.shape
        return (r, c) if 0 <= r < h and 0 <= c < w else None

    def full(self, rc: tuple[int, int]) -> tuple[int, int]:
        return (int(rc[0]) + self.window.r0, int(rc[1]) + self.window.c0)

    def cell_goal(self, rc: tuple[int, int]) -> np.ndarray | None:
        """A one-cell goal mask, or None when the cell lies outside the window."""
        loc = self.local(rc)
        if loc is None:
            return None
        g = np.zeros(self.traversible.shape, dtype=bool)
        g[loc] = True
        return g

    def area_goal(self, cells_full: np.ndarray, radius_cells: float, avoid: np.ndarray | None = None,
                  escape_cells: int = 5) -> np.ndarray | None:
        """Traversible cells within `radius_cells` of any of `cells_full` ((K, 2) full-grid cells),
        measured along paths through cells that are not known obstacles, so a cell behind a wall
        is not "near" an object however close it is. The first `escape_cells` around the cells
        count as passable (an object stands among its own clutter: a tv on its stand, a chair at a
        table). `avoid` (full grid) removes cells, such as spots already found useless. Falls back
        to the near cells themselves when none is traversible; None when no cell lies in the window."""
        from scipy import ndimage

        rc = np.asarray(cells_full, dtype=np.int64).reshape(-1, 2) - (self.window.r0, self.window.c0)
        h, w = self.traversible.shape
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < h) & (rc[:, 1] >= 0) & (rc[:, 1] < w)
        if not inside.any():
            return None
        seed = np.zeros((h, w), dtype=bool)
        seed[rc[inside, 0], rc[inside, 1]] = True
        if radius_cells <= 0:
            return seed
        ring = ndimage.distance_transform_edt(~seed) <= escape_cells
        # marching stops just past the radius: every cell within it has its exact distance
        near = geodesic_distance(~self.obstacle | ring, seed, band=radius_cells + 2.0) <= radius_cells
        if avoid is not None:
            near &= ~self.window.crop(avoid)
        goal = near & self.traversible
        return goal if goal.any() else (near if near.any() else None)


class GoalFollower:
    """Planner + short-term goals + collision recovery for one agent on one map grid."""

    def __init__(self, grid: GridSpec, agent: AgentSpec | None = None, config: FollowConfig | None = None,
                 seed: int = 0) -> None:
        self.grid = grid
        self.agent = agent or AgentSpec()
        self.config = config or FollowConfig()
        self.planner = FMMPlanner(self.config.planner)
        self.rng = np.random.default_rng(seed)
        self.blocked = np.zeros(grid.shape, dtype=bool)  # agent-centre cells known to collide
        self.last_action: Action | None = None
        self._bumps = 0
        self._recovery: list[Action] = []

    def reset(self) -> None:
        self.blocked[:] = False
        self.last_action = None
        self._bumps = 0
        self._recovery = []

    # ---- collisions ---------------------------------------------------------------------------
    def recover(self, obs: Observation) -> tuple[Action | None, bool]:
        """(recovery action or None, whether the agent just got stuck).

        A bump blocks the cells the step aimed at; `bumps_before_recovery` bumps in a row start a
        short random turn-away, after which the caller should pick its goal afresh."""
        stuck = False
        if self.last_action == Action.MOVE_FORWARD and obs.collided:
            self._mark_collision(obs.pose)
            self._bumps += 1
            if self._bumps >= self.config.bumps_before_recovery and not self._recovery:
                turn = Action.TURN_LEFT if self.rng.random() < 0.5 else Action.TURN_RIGHT
                self._recovery = [turn] * int(self.rng.integers(2, 5)) + [Action.MOVE_FORWARD]
                stuck = True
        elif self.last_action == Action.MOVE_FORWARD:
            self._bumps = 0
        if self._recovery:
            return self.remember(self._recovery.pop(0)), stuck
        return None, stuck

    def _mark_collision(self, pose: Pose) -> None:
        """Block the centre positions the failed step aimed at (something the camera missed:
        too low, too high or too thin for the obstacle band), a small patch 2/3 to 1 step ahead."""
        res = self.grid.metres_per_pixel
        step = self.agent.forward_step_m
        half_w = self.config.collision_half_width_cells
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        for fx in np.arange(step * 2 / 3, step + 1e-9, res / 2):
            for lat in range(-half_w, half_w + 1):
                ly = lat * res
                x = pose.x + fx * c - ly * s
                y = pose.y + fx * s + ly * c
                r, col = self.grid.world_to_cell(x, y)
                if self.grid.in_bounds(r, col):
                    self.blocked[r, col] = True

    # ---- planning -----------------------------------------------------------------------------
    def plan(self, pose: Pose, obstacle: np.ndarray, explored: np.ndarray,
             points: list[tuple[int, int]] = ()) -> Plan:
        """The planning window around the known map, the agent and `points` (goals to keep inside)."""
        agent_rc = self.grid.world_to_cell(pose.x, pose.y)
        win = known_window(explored | obstacle, [agent_rc] + list(points), self.config.planner.window_margin_cells)
        a_rc = (agent_rc[0] - win.r0, agent_rc[1] - win.c0)
        trav = self.planner.traversible(win.crop(obstacle), win.crop(self.blocked), a_rc)
        return Plan(win, trav, a_rc, win.crop(explored), win.crop(obstacle), pose, explored, obstacle)

    def distance_from_agent(self, plan: Plan) -> np.ndarray:
        """Geodesic cells from the agent over the plan's traversible cells (inf where unreachable)."""
        src = np.zeros(plan.traversible.shape, dtype=bool)
        src[plan.agent_rc] = True
        return self.planner.distance_to(plan.traversible, src)

    def towards(self, plan: Plan, goal: np.ndarray) -> tuple[Action | None, bool]:
        """(action, False) while walking; (None, True) once within reach of `goal` (a window mask);
        (None, False) when no short-term goal leads closer (unreachable from here)."""
        dist = self.planner.distance_to_reach(plan.traversible, goal, plan.agent_rc)
        stg, reached = self.planner.short_term_goal(dist, plan.agent_rc)
        if reached or stg == plan.agent_rc:
            return None, reached
        aim = self.planner.heading_target(dist, plan.traversible, plan.agent_rc, stg)
        tx, ty = self.grid.cell_to_world(aim[0] + plan.window.r0, aim[1] + plan.window.c0)
        return self.remember(self._towards_world(plan.pose, tx, ty)), False

    def _towards_world(self, pose: Pose, tx: float, ty: float) -> Action:
        # action_towards works in (row, col) = (y, x) coordinates.
        # Hysteresis: while walking, tolerate a wider error before turning. With 30-degree turns a
        # path 15 degrees off every heading otherwise costs a turn per step (F T F T ...).
        tol = self.agent.turn_deg * (self.config.walking_tolerance if self.last_action == Action.MOVE_FORWARD else 0.5)
        return action_towards((pose.y, pose.x), pose.heading, (ty, tx), self.agent.turn_deg, tol)

    def remember(self, action: Action) -> Action:
        self.last_action = action
        return action
