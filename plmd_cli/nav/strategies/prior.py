"""`prior`: the L3MVN / OpenFMNav skeleton with co-occurrence statistics in place of the LLM.

Every 25 steps (and whenever the current frontier is reached or blocked): the frontier pieces
larger than 4 cells whose path distance from the robot lies in 0.5-5 m; of those, the 4 largest;
for each, the categories within 4 m of its centroid on the robot's map (on PLMD's completed map
where the assist has one: "frontiers recomputed on the completed map for the scorer"); score =
P(goal | those categories) from the training houses' true maps (plmd_cli.nav.cooccurrence). The
best piece wins if it scores clearly (clear_margin) above the runner-up; otherwise, and when no
piece lies in the band, the nearest sizeable frontier, chosen as FBE chooses.

With the PLMD assist steering by the belief (AssistConfig.goal): "frontier" replaces this rule by
the belief's (the frontier with the most goal probability per metre, plmd_cli.nav.belief);
"blend" keeps it, scores each piece by the mean of its co-occurrence score and its share of the
belief's goal mass, and falls back to the belief's best frontier instead of the nearest one.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from plmd_cli.mapping.explore import FrontierGoals
from plmd_cli.mapping.frontier import frontier_pieces
from plmd_cli.nav.belief import best, shares
from plmd_cli.nav.cooccurrence import categories_near, load_cooccurrence
from plmd_cli.nav.strategies.base import FrontierStrategy


class PriorGoals(FrontierGoals):
    """FrontierGoals whose choice scores frontier pieces by what is mapped around them."""

    def __init__(self, grid, planner, agent, config, robot) -> None:
        super().__init__(grid, planner, agent, config)
        self.robot = robot
        self.prior = robot.config.prior
        self.table = load_cooccurrence()
        self.last_scores: list[tuple[float, tuple[int, int]]] = []  # (score, centroid) of the last decision
        self.blend = None  # a PlmdAssist whose belief is averaged into the score (AssistConfig.goal "blend")

    def update(self, plan) -> None:
        # L3MVN re-decides at every global step: the old goal is not kept just because it is still
        # a frontier (FBE keeps it), so a better-scored piece can take over.
        if self._since_plan + 1 >= self.config.replan_every:
            self.goal = None
        super().update(plan)

    def choose(self, plan, front: np.ndarray):
        p = self.prior
        res = self.grid.metres_per_pixel
        pieces = frontier_pieces(front, p.min_piece_cells)
        if not pieces:
            return super().choose(plan, front)
        dist = self.planner.distance_to(plan.traversible, self._agent_source(plan)) * res
        band = []
        for k, piece in enumerate(pieces):
            d = float(dist[piece[:, 0], piece[:, 1]].min())
            if p.min_distance_m <= d <= p.max_distance_m:
                band.append((k, piece))
        band = sorted(band, key=lambda kp: len(kp[1]), reverse=True)[: p.top_pieces]
        sizeable = np.zeros_like(front)
        for piece in pieces:
            sizeable[piece[:, 0], piece[:, 1]] = True
        share, values = self._belief(plan, pieces, dist / res)
        if not band:
            self.last_scores = []
            top = best(values)
            return top.cell if top is not None else super().choose(plan, sizeable)
        context = self.robot.context_labels()
        goal = self.robot.goal.category
        scored = []
        for k, piece in band:
            centroid = plan.full(tuple(np.rint(piece.mean(axis=0)).astype(int)))
            cats = categories_near(context, centroid, p.context_radius_m / res, self.robot.palette)
            score = self.table.score(goal, cats)
            if share is not None:  # blend: the mean of the co-occurrence score and the belief's share
                score = 0.5 * (score + share.get(k, 0.0))
            scored.append((score, centroid, piece))
        scored.sort(key=lambda s: -s[0])
        self.last_scores = [(s, c) for s, c, _ in scored]
        if len(scored) == 1 or scored[0][0] - scored[1][0] >= p.clear_margin:
            piece = scored[0][2]
            k = int(np.argmin(dist[piece[:, 0], piece[:, 1]]))
            return plan.full((int(piece[k, 0]), int(piece[k, 1])))
        top = best(values)
        return top.cell if top is not None else super().choose(plan, sizeable)

    def _belief(self, plan, pieces: list[np.ndarray], dist: np.ndarray):
        """(each piece's share of the goal mass, the values) with a blending belief, else (None, []);
        `dist`: the robot's path distance field in cells."""
        if self.blend is None or self.blend.probabilities is None:
            return None, []
        full = [piece + (plan.window.r0, plan.window.c0) for piece in pieces]
        values = self.blend.frontier_values(self.robot, full, [dist[q[:, 0], q[:, 1]] for q in pieces])
        return (shares(values) if values and any(v.mass > 0 for v in values) else None), values

    @staticmethod
    def _agent_source(plan) -> np.ndarray:
        src = np.zeros(plan.traversible.shape, dtype=bool)
        src[plan.agent_rc] = True
        return src


class PriorStrategy(FrontierStrategy):
    name = "prior"
    summary = ("L3MVN / OpenFMNav skeleton: every 25 steps the 4 largest frontier pieces at 0.5-5 m are scored by "
               "P(goal | categories mapped within 4 m), from co-occurrence in the training houses' true maps; "
               "the clear winner, else the nearest sizeable frontier.")
    limits = "No language or vision model: a co-occurrence table stands in for the LLM's common sense."

    def make_goals(self, robot, cfg):
        cfg = replace(cfg, replan_every=robot.config.prior.every)
        return PriorGoals(robot.grid, robot.follower.planner, robot.sim.agent, cfg, robot)

    def attach_belief(self, robot, assist) -> None:
        if assist.config.goal == "blend":
            self.goals.blend = assist  # its score reads the belief
        else:
            super().attach_belief(robot, assist)  # frontier: the belief's choice replaces the score
