"""Frontier-based exploration (FBE, Yamauchi 1997) on the semantic mapper's map.

Every `replan_every` steps (or when the goal is reached or becomes unreachable) the long-term
goal becomes the frontier cell with the smallest geodesic distance from the agent, ignoring cells
closer than `min_goal_distance_m`: the ring of floor right around the agent is below the camera's
view and fills in as soon as the agent moves, so chasing it wastes steps. The FMM planner then
walks towards the goal one short-term goal at a time. Bumps are written into a collision map that
the planner treats as obstacles, and repeated bumps trigger a short random turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from plmd_cli.mapping.disc import stamp_disc
from plmd_cli.mapping.frontier import fill_small_holes, frontier_mask
from plmd_cli.mapping.mapper import SemanticMapper
from plmd_cli.mapping.planner import FMMPlanner, PlannerConfig, action_towards, known_window
from plmd_cli.world.types import Action, AgentSpec, Observation, Pose


@dataclass(frozen=True)
class ExploreConfig:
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


class FrontierExplorer:
    """Chooses actions for FBE. Call `act(obs)` after `mapper.update(obs)`."""

    def __init__(self, mapper: SemanticMapper, agent: AgentSpec | None = None,
                 config: ExploreConfig | None = None, seed: int = 0) -> None:
        self.mapper = mapper
        self.agent = agent or AgentSpec()
        self.config = config or ExploreConfig()
        self.planner = FMMPlanner(self.config.planner)
        self.rng = np.random.default_rng(seed)
        self.blocked = np.zeros(mapper.grid.shape, dtype=bool)
        self.retired = np.zeros(mapper.grid.shape, dtype=bool)  # frontier cells not to chase again
        self.goal_history = np.zeros(mapper.grid.shape, dtype=np.float32)  # goals chosen near each cell
        self.goal: tuple[int, int] | None = None
        self._goal_age = 0
        self._since_plan = 0
        self._last_action: Action | None = None
        self._bumps = 0
        self._recovery: list[Action] = []

    def reset(self) -> None:
        self.blocked[:] = False
        self.retired[:] = False
        self.goal_history[:] = 0.0
        self.goal = None
        self._goal_age = 0
        self._since_plan = 0
        self._last_action = None
        self._bumps = 0
        self._recovery = []

    # -------------------------------------------------------------------------------------
    def act(self, obs: Observation) -> Action:
        pose = obs.pose
        if self._last_action == Action.MOVE_FORWARD and obs.collided:
            self._mark_collision(pose)
            self._bumps += 1
            if self._bumps >= 3 and not self._recovery:
                turn = Action.TURN_LEFT if self.rng.random() < 0.5 else Action.TURN_RIGHT
                self._recovery = [turn] * int(self.rng.integers(2, 5)) + [Action.MOVE_FORWARD]
                self.goal = None
        elif self._last_action == Action.MOVE_FORWARD:
            self._bumps = 0
        if self._recovery:
            return self._remember(self._recovery.pop(0))

        agent_rc = self.mapper.grid.world_to_cell(pose.x, pose.y)
        m = self.mapper
        obstacle, explored = m.obstacle, m.explored
        win = known_window(explored | obstacle, [agent_rc] + ([self.goal] if self.goal else []),
                           self.config.planner.window_margin_cells)
        a_rc = (agent_rc[0] - win.r0, agent_rc[1] - win.c0)
        trav = self.planner.traversible(win.crop(obstacle), win.crop(self.blocked), a_rc)

        self._since_plan += 1
        self._goal_age += 1
        ctx = (win, trav, a_rc, win.crop(explored), win.crop(obstacle))
        if self.goal is not None and self._goal_age > self.config.max_goal_steps:
            self._retire_goal(self.config.retire_radius_m)  # taking too long: try elsewhere
        if self.goal is not None and not self._still_frontier(explored, obstacle):
            self.goal = None  # its unknown neighbours were seen: the frontier moved on
        if self.goal is None or self._since_plan >= self.config.replan_every:
            self._since_plan = 0
            front = self._frontier_cells(*ctx)
            keep = False
            if self.goal is not None:
                gr, gc = self.goal[0] - win.r0, self.goal[1] - win.c0
                keep = 0 <= gr < front.shape[0] and 0 <= gc < front.shape[1] and bool(front[gr, gc])
            if not keep:
                self._set_goal(self._choose_goal(win, trav, a_rc, front, pose.heading, win.crop(explored)))
        for _attempt in range(3):
            if self.goal is None:
                return self._remember(Action.TURN_LEFT)  # nothing known to explore: look around
            g = np.zeros(trav.shape, dtype=bool)
            gr, gc = self.goal[0] - win.r0, self.goal[1] - win.c0
            if not (0 <= gr < g.shape[0] and 0 <= gc < g.shape[1]):
                self._retire_goal(0.0)
                continue
            g[gr, gc] = True
            dist = self.planner.distance_to(trav, g)
            stg, reached = self.planner.short_term_goal(dist, a_rc)
            if reached or stg == a_rc:
                # Reached: the unknown beside it sits in the camera's blind zone right now and is
                # seen later from further away, so retire the whole neighbourhood. Unreachable:
                # retire just the cell. Then pick a new goal at once.
                self._retire_goal(self.config.retire_radius_m if reached else 0.0)
                self._set_goal(self._choose_goal(win, trav, a_rc, self._frontier_cells(*ctx), pose.heading, win.crop(explored)))
                self._since_plan = 0
                continue
            aim = self.planner.heading_target(dist, trav, a_rc, stg)
            tx, ty = m.grid.cell_to_world(aim[0] + win.r0, aim[1] + win.c0)
            return self._remember(self._towards_world(pose, tx, ty))
        return self._remember(Action.TURN_LEFT)

    def _set_goal(self, goal: tuple[int, int] | None) -> None:
        if goal != self.goal:
            self._goal_age = 0
            if goal is not None:
                stamp_disc(self.goal_history, goal, self._cells(self.config.revisit_radius_m), 1.0, add=True)
        self.goal = goal

    def _cells(self, metres: float) -> int:
        return int(round(metres / self.mapper.grid.metres_per_pixel))

    def _retire_goal(self, radius_m: float) -> None:
        if self.goal is None:
            return
        stamp_disc(self.retired, self.goal, self._cells(radius_m))
        self.goal = None
        self._goal_age = 0

    # -------------------------------------------------------------------------------------
    def _towards_world(self, pose: Pose, tx: float, ty: float) -> Action:
        # action_towards works in (row, col) = (y, x) coordinates
        # Hysteresis: while walking, tolerate a wider error before turning. With 30-degree turns a
        # path 15 degrees off every heading otherwise costs a turn per step (F T F T ...).
        tol = self.agent.turn_deg * (self.config.walking_tolerance if self._last_action == Action.MOVE_FORWARD else 0.5)
        return action_towards((pose.y, pose.x), pose.heading, (ty, tx), self.agent.turn_deg, tol)

    def _remember(self, a: Action) -> Action:
        self._last_action = a
        return a

    def _frontier_cells(self, win, trav, a_rc, explored, obstacle) -> np.ndarray:
        front = frontier_mask(explored, obstacle, self.config.max_hole_cells) & trav & ~win.crop(self.retired)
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
        h, w = explored.shape
        if obstacle[r, c]:
            return False
        nb = explored[max(0, r - 1) : r + 2, max(0, c - 1) : c + 2]
        return not nb.all()

    def _choose_goal(self, win, trav, a_rc, front, heading: float = 0.0, explored=None) -> tuple[int, int] | None:
        if not front.any():
            return None
        src = np.zeros(trav.shape, dtype=bool)
        src[a_rc] = True
        dist = self.planner.distance_to(trav, src)
        d = np.where(front, dist, np.inf)
        if not np.isfinite(d).any():
            return None
        min_cells = self.config.min_goal_distance_m / self.mapper.grid.metres_per_pixel
        # Turning costs steps too: add the turns needed to face the goal, in forward-step units,
        # so that of two similar frontiers the one ahead wins and the agent does not flip-flop.
        rows, cols = np.indices(d.shape)
        rel = np.arctan2(rows - a_rc[0], cols - a_rc[1]) - heading
        rel = np.abs((rel + np.pi) % (2 * np.pi) - np.pi)
        turn_cells = rel / math.radians(self.agent.turn_deg) * self.config.planner.step_cells
        cost = d + self.config.turn_cost_weight * turn_cells
        # FBE's classic failure is ping-pong between two frontiers that never resolve; every goal
        # already chosen nearby makes a cell dearer, so the agent moves on to new ground.
        cost = cost + self.config.revisit_penalty_cells * win.crop(self.goal_history)
        if self.config.gain_weight > 0:
            # Information gain: unknown cells in a box around the frontier cell. A doorway into an
            # unseen room beats a sliver of unknown behind a sofa at the same distance.
            from scipy import ndimage

            k = 2 * int(round(self.config.gain_radius_m / self.mapper.grid.metres_per_pixel)) + 1
            unknown = ~fill_small_holes(explored, self.config.max_hole_cells)
            gain = ndimage.uniform_filter(unknown.astype(np.float32), size=k, mode="constant") * (k * k)
            cost = cost - self.config.gain_weight * gain
        far = np.where(d >= min_cells, cost, np.inf)
        pick = far if np.isfinite(far).any() else cost
        k = int(np.argmin(pick))
        r, c = divmod(k, pick.shape[1])
        return (r + win.r0, c + win.c0)

    def _mark_collision(self, pose: Pose) -> None:
        """Block the centre positions the failed step aimed at (something the camera missed:
        too low, too high or too thin for the obstacle band), a small patch 2/3 to 1 step ahead."""
        res = self.mapper.grid.metres_per_pixel
        step = self.agent.forward_step_m
        half_w = self.config.collision_half_width_cells
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        for fx in np.arange(step * 2 / 3, step + 1e-9, res / 2):
            for lat in range(-half_w, half_w + 1):
                ly = lat * res
                x = pose.x + fx * c - ly * s
                y = pose.y + fx * s + ly * c
                r, col = self.mapper.grid.world_to_cell(x, y)
                if self.mapper.grid.in_bounds(r, col):
                    self.blocked[r, col] = True


def explored_fraction(mapper: SemanticMapper, navigable: np.ndarray) -> float:
    """Share of the scene's navigable cells that the map has explored (same grid)."""
    nav = np.asarray(navigable, dtype=bool)
    total = int(nav.sum())
    return float((mapper.explored & nav).sum() / total) if total else 0.0


def run_exploration(sim, scene, start: Pose, steps: int, mapper: SemanticMapper,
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
