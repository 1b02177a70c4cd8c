"""`prior`: the L3MVN / OpenFMNav skeleton with co-occurrence statistics in place of the LLM.

Every 25 steps (and whenever the current frontier is reached or blocked): the frontier pieces
larger than 4 cells whose path distance from the robot lies in 0.5-5 m; of those, the 4 largest;
for each, the categories within 4 m of its centroid on the robot's map (on PLMD's completed map
where the assist has one: "frontiers recomputed on the completed map for the scorer"); score =
P(goal | those categories) from the training houses' true maps (plmd_cli.nav.cooccurrence). The
best piece wins if it scores clearly (clear_margin) above the runner-up; otherwise, and when no
piece lies in the band, the nearest sizeable frontier, chosen as FBE chooses.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import ndimage

from plmd_cli.mapping.explore import FrontierGoals
from plmd_cli.nav.cooccurrence import categories_near, load_cooccurrence
from plmd_cli.nav.strategies.base import FrontierStrategy


def frontier_pieces(front: np.ndarray, min_cells: int) -> list[np.ndarray]:
    """8-connected pieces of a frontier mask with at least `min_cells` cells, as (K, 2) arrays."""
    lab, n = ndimage.label(front, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return []
    order = np.argsort(lab.ravel(), kind="stable")
    flat = lab.ravel()[order]
    starts = np.searchsorted(flat, np.arange(1, n + 1))
    ends = np.searchsorted(flat, np.arange(1, n + 1), side="right")
    w = front.shape[1]
    pieces = []
    for s, e in zip(starts, ends):
        if e - s >= min_cells:
            idx = order[s:e]
            pieces.append(np.stack([idx // w, idx % w], axis=1))
    return pieces


class PriorGoals(FrontierGoals):
    """FrontierGoals whose choice scores frontier pieces by what is mapped around them."""

    def __init__(self, grid, planner, agent, config, robot) -> None:
        super().__init__(grid, planner, agent, config)
        self.robot = robot
        self.prior = robot.config.prior
        self.table = load_cooccurrence()
        self.last_scores: list[tuple[float, tuple[int, int]]] = []  # (score, centroid) of the last decision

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
        for piece in pieces:
            d = float(dist[piece[:, 0], piece[:, 1]].min())
            if p.min_distance_m <= d <= p.max_distance_m:
                band.append(piece)
        band = sorted(band, key=len, reverse=True)[: p.top_pieces]
        sizeable = np.zeros_like(front)
        for piece in pieces:
            sizeable[piece[:, 0], piece[:, 1]] = True
        if not band:
            self.last_scores = []
            return super().choose(plan, sizeable)
        context = self.robot.context_labels()
        goal = self.robot.goal.category
        scored = []
        for piece in band:
            centroid = plan.full(tuple(np.rint(piece.mean(axis=0)).astype(int)))
            cats = categories_near(context, centroid, p.context_radius_m / res, self.robot.palette)
            scored.append((self.table.score(goal, cats), centroid, piece))
        scored.sort(key=lambda s: -s[0])
        self.last_scores = [(s, c) for s, c, _ in scored]
        if len(scored) == 1 or scored[0][0] - scored[1][0] >= p.clear_margin:
            piece = scored[0][2]
            k = int(np.argmin(dist[piece[:, 0], piece[:, 1]]))
            return plan.full((int(piece[k, 0]), int(piece[k, 1])))
        return super().choose(plan, sizeable)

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
