"""`mcoconav`: the MCoCoNav skeleton for Multi-Robot ObjectNav, with the co-occurrence scorer in
place of its vision-language model.

Each robot keeps its own map; the team map is their element-wise maximum. Every 25 steps the team
decides: robots in turn (robot 0 first) score the frontier pieces of the team map that are still
free (score = P(goal | categories within 4 m of the piece's centroid) - w * path distance / map
diagonal) and take the best, which is then no longer free for the robots after them. A robot
keeps its frontier while it is more than 1.25 m away from it; a robot that reaches its frontier
between decisions, or finds it blocked, takes the best free piece at once; a stuck robot gets a
random free piece. Every robot heads for the goal as soon as the team map shows it, and the
episode ends for all when one robot STOPs.

With the PLMD assist steering by the belief (AssistConfig.goal), each robot reads its own
completion, with the team map's unknown cells: "frontier" takes the free piece with the most goal
probability per metre behind it (plmd_cli.nav.belief); "blend" scores each free piece by the mean
of its co-occurrence score and its share of the goal mass, minus the same distance term.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from plmd_cli.labelmap import UNKNOWN, tensor_to_labels
from plmd_cli.mapping.frontier import frontier_mask, frontier_pieces
from plmd_cli.mapping.planner import known_window
from plmd_cli.nav.belief import best as best_value, shares
from plmd_cli.nav.cooccurrence import categories_near, load_cooccurrence
from plmd_cli.nav.robot import EXPLORE, Target
from plmd_cli.nav.strategies.base import Strategy


class Coordinator:
    """The team's shared state: the merged map, the frontier pieces and who has which."""

    def __init__(self, team) -> None:
        self.team = team
        self.config = team.robots[0].config.mco
        self.table = load_cooccurrence()
        self.rng = np.random.default_rng(team.seed)
        self.goals: dict[int, tuple[int, int] | None] = {r.index: None for r in team.robots}
        self._map_step = -1
        self._map = None
        self._decided = -1

    # ---- the team map ---------------------------------------------------------------------------
    def team_map(self) -> np.ndarray:
        step = sum(r.steps for r in self.team.robots)
        if step != self._map_step:
            self._map = functools.reduce(np.maximum, [r.mapper.map_tensor for r in self.team.robots])
            self._map_step = step
        return self._map

    def _snapshot(self):
        """(window, traversible, frontier pieces (full-grid cells), per-robot distance fields)."""
        robots = self.team.robots
        r0 = robots[0]
        m = self.team_map()
        n = r0.palette.n
        obstacle, explored = m[n] > 0.5, m[n + 1] > 0.5
        cells = [r.cell for r in robots]
        win = known_window(explored | obstacle, cells, r0.follower.config.planner.window_margin_cells)
        planner = r0.follower.planner
        trav = planner.traversible(win.crop(obstacle), None, (cells[0][0] - win.r0, cells[0][1] - win.c0))
        for r, c in cells[1:]:  # every robot stands on free floor
            trav[max(0, r - win.r0 - 1) : r - win.r0 + 2, max(0, c - win.c0 - 1) : c - win.c0 + 2] = True
        front = frontier_mask(win.crop(explored), win.crop(obstacle), r0.config.explore.max_hole_cells) & trav
        pieces = [p + (win.r0, win.c0) for p in frontier_pieces(front, self.config.min_piece_cells)]
        dist = {}
        for r in robots:
            src = np.zeros(trav.shape, dtype=bool)
            src[r.cell[0] - win.r0, r.cell[1] - win.c0] = True
            dist[r.index] = planner.distance_to(trav, src)
        return win, pieces, dist

    # ---- decisions ------------------------------------------------------------------------------
    def decide(self, t: int) -> None:
        """The team decision, once per global step."""
        if t == self._decided:
            return
        self._decided = t
        win, pieces, dist = self._snapshot()
        res = self.team.robots[0].grid.metres_per_pixel
        free = list(range(len(pieces)))
        for robot in self.team.robots:
            goal = self.goals[robot.index]
            if goal is not None and self._path_cells(dist[robot.index], win, goal) * res > self.config.keep_distance_m:
                free = [k for k in free if not self._contains(pieces[k], goal, res)]
                continue
            self.goals[robot.index] = self._best(robot, pieces, free, dist[robot.index], win)
            free = [k for k in free if not self._contains(pieces[k], self.goals[robot.index], res)]

    def reassign(self, robot, random: bool = False) -> None:
        """A new frontier for one robot now (reached, blocked or stuck): the best free one, or any."""
        win, pieces, dist = self._snapshot()
        res = robot.grid.metres_per_pixel
        taken = [g for i, g in self.goals.items() if i != robot.index and g is not None]
        free = [k for k in range(len(pieces)) if not any(self._contains(pieces[k], g, res) for g in taken)]
        if random and free:
            piece = pieces[free[int(self.rng.integers(len(free)))]]
            self.goals[robot.index] = tuple(int(v) for v in piece[int(self.rng.integers(len(piece)))])
        else:
            self.goals[robot.index] = self._best(robot, pieces, free, dist[robot.index], win)

    def _best(self, robot, pieces, free, dist, win):
        if not free:
            return None
        res = robot.grid.metres_per_pixel
        labels = robot.context_labels()
        team_labels = tensor_to_labels(self.team_map())
        labels = np.where(team_labels != 0, team_labels, labels)  # the team's knowledge first, then PLMD's guesses
        diag = math.hypot(*robot.grid.shape)
        rule, values = self._belief(robot, pieces, dist, win, team_labels == UNKNOWN)
        if rule == "frontier":  # the belief's choice among the free pieces
            top = best_value(values, set(free))
            if top is not None:
                return top.cell
        share = shares(values) if rule == "blend" else None
        best, best_cell = -math.inf, None
        for k in free:
            piece = pieces[k]
            local = piece - (win.r0, win.c0)
            d = dist[local[:, 0], local[:, 1]]
            if not np.isfinite(d).any():
                continue
            j = int(np.argmin(d))
            centroid = tuple(np.rint(piece.mean(axis=0)).astype(int))
            cats = categories_near(labels, centroid, self.config.context_radius_m / res, robot.palette)
            score = self.table.score(robot.goal.category, cats)
            if share is not None:  # blend: the mean of the co-occurrence score and the belief's share
                score = 0.5 * (score + share.get(k, 0.0))
            score -= self.config.distance_weight * float(d[j]) / diag
            if score > best:
                best, best_cell = score, (int(piece[j, 0]), int(piece[j, 1]))
        return best_cell

    @staticmethod
    def _belief(robot, pieces, dist, win, unknown):
        """(the assist's goal rule, the team frontiers' values under the robot's own belief), or
        (None, []) without a belief to steer by. Every piece is a source, taken or not, so that each
        unknown cell counts behind the frontier it is really reached through."""
        assist = robot.assist
        if assist is None or assist.config.goal == "candidate" or assist.probabilities is None:
            return None, []
        reach = [dist[p[:, 0] - win.r0, p[:, 1] - win.c0] for p in pieces]
        values = assist.frontier_values(robot, pieces, reach, unknown)
        return (assist.config.goal, values) if any(v.mass > 0 for v in values) else (None, [])

    @staticmethod
    def _path_cells(dist, win, cell) -> float:
        """Path distance in cells of a full-grid cell in a window's distance field (inf outside)."""
        r, c = cell[0] - win.r0, cell[1] - win.c0
        if not (0 <= r < dist.shape[0] and 0 <= c < dist.shape[1]):
            return math.inf
        return float(dist[r, c])  # cells

    @staticmethod
    def _contains(piece, cell, res) -> bool:
        if cell is None:
            return False
        return bool((np.abs(piece - np.asarray(cell)).max(axis=1) <= 1).any())


class McoConavStrategy(Strategy):
    name = "mcoconav"
    summary = ("MCoCoNav skeleton (MRON): team map = max of the robots' maps; every 25 steps robots in turn take the "
               "best remaining team frontier by co-occurrence score and path distance; keep it while > 1.25 m away; "
               "a stuck robot gets a random one.")
    limits = "No vision-language model (co-occurrence scorer); robots pass through each other; no communication limits."
    tasks = ("mron",)

    def __init__(self, robot, team) -> None:
        super().__init__(robot, team)
        if "mcoconav" not in team.shared:  # one coordinator per team, made by its first robot
            team.shared["mcoconav"] = Coordinator(team)
        self.coord = team.shared["mcoconav"]

    def located(self, robot, plan):
        return robot.mapped_goal(self.coord.team_map())  # the team map shows everyone the goal

    def update(self, robot, plan, t: int) -> None:
        if (t - 1) % self.coord.config.every == 0:
            self.coord.decide(t)
        elif self.coord.goals[robot.index] is None:
            self.coord.reassign(robot)

    def current(self, robot):
        g = self.coord.goals[robot.index]
        return None if g is None else Target(EXPLORE, np.array([g]), 0.0, "frontier")

    def finished(self, robot, plan, reached: bool) -> None:
        self.coord.goals[robot.index] = None
        self.coord.reassign(robot)

    def forget(self, robot) -> None:
        self.coord.reassign(robot, random=True)
