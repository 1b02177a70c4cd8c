"""Fast Marching planner on the dilated obstacle map (scikit-fmm), SemExp style.

Unknown cells count as traversable (optimistic planning, as in SemExp); obstacles are dilated by
the agent's radius; cells where the agent bumped into something are blocked. The geodesic distance
field to the goal gives a short-term goal: the cell with the lowest distance on a disc of
`step_cells` around the agent (SemExp's 5-cell ring), and the action turns towards it or steps.

For speed every field is computed on a window around the known part of the map, not the whole
480 x 480 grid: unknown space far outside what was seen never lies on a shortest path worth taking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import skfmm

from plmd_cli.mapping.disc import dilate, disk
from plmd_cli.world.types import Action


@dataclass(frozen=True)
class PlannerConfig:
    obstacle_dilation_cells: int = 4  # 20 cm: the 18 cm agent radius plus the half cell lost to rasterising
    step_cells: int = 5  # short-term goal ring radius (one 25 cm forward step)
    # The heading aims at a carrot further down the path when it is in plain sight: the angle to a
    # 5-cell goal flips sign from step to step, which costs a zig-zag of turns.
    lookahead_cells: int = 12
    window_margin_cells: int = 20
    goal_reached_cells: float = 2.0


@dataclass
class Window:
    """A rectangle [r0:r1, c0:c1] of the full grid."""

    r0: int
    r1: int
    c0: int
    c1: int

    def crop(self, a: np.ndarray) -> np.ndarray:
        return a[self.r0 : self.r1, self.c0 : self.c1]


def known_window(known: np.ndarray, extra: list[tuple[int, int]], margin: int) -> Window:
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    pts_r = [r for r, _ in extra]
    pts_c = [c for _, c in extra]
    if rows.size:
        pts_r += [int(rows[0]), int(rows[-1])]
        pts_c += [int(cols[0]), int(cols[-1])]
    h, w = known.shape
    return Window(
        max(0, min(pts_r) - margin), min(h, max(pts_r) + margin + 1),
        max(0, min(pts_c) - margin), min(w, max(pts_c) + margin + 1),
    )


def geodesic_distance(traversible: np.ndarray, sources: np.ndarray, band: float = 0.0) -> np.ndarray:
    """Geodesic distance in cells from `sources` through `traversible`; inf where unreachable.

    With `band` > 0 the march stops once it passes that distance: every cell nearer than `band`
    has its exact value (fast marching settles cells in order of distance), the rest read inf.
    """
    if not sources.any():
        return np.full(traversible.shape, np.inf)
    phi = np.ma.MaskedArray(np.ones(traversible.shape), mask=~(traversible | sources))
    phi[sources] = 0.0
    try:
        d = skfmm.distance(phi, dx=1.0, narrow=band)
    except ValueError:  # no zero contour inside the unmasked region
        return np.full(traversible.shape, np.inf)
    out = np.ma.filled(d.astype(np.float64), np.inf)
    out[sources] = 0.0
    return out


def distance_to_reach(traversible: np.ndarray, goal: np.ndarray, agent_rc: tuple[int, int]) -> np.ndarray:
    """The goal's distance field, exact on every cell no farther from the goal than the agent.

    That is all a step towards the goal reads (the lowest cell around the agent), and marching only
    that far is cheaper than the whole window (measured 2.3x less marching time on large-set FBE
    episodes, 1.6x on MRON ones, whose goals lie further away).
    The band starts at twice the straight-line distance (a lower bound of the geodesic one) and
    doubles until the agent is inside it, or the march ends short of it (the agent is cut off).
    """
    if not goal.any():
        return np.full(traversible.shape, np.inf)
    gr, gc = np.nonzero(goal)
    band = 2.0 * float(np.sqrt(((gr - agent_rc[0]) ** 2 + (gc - agent_rc[1]) ** 2).min())) + 40.0
    whole = 2.0 * float(np.hypot(*traversible.shape))
    while band < whole:
        dist = geodesic_distance(traversible, goal, band)
        if dist[agent_rc] < band - 1.0:
            return dist
        settled = dist[np.isfinite(dist)]
        if settled.size and settled.max() < band - 2.0:  # nothing left to march: unreachable
            return dist
        band *= 2.0
    return geodesic_distance(traversible, goal)


class FMMPlanner:
    def __init__(self, config: PlannerConfig | None = None) -> None:
        self.config = config or PlannerConfig()
        self._selem = disk(self.config.obstacle_dilation_cells)

    def traversible(self, obstacle: np.ndarray, blocked: np.ndarray | None, agent_rc: tuple[int, int]) -> np.ndarray:
        trav = ~dilate(obstacle, self._selem)
        if blocked is not None:  # centre positions known to collide: already in agent-centre space
            trav &= ~blocked
        # the agent is standing here, so its own neighbourhood is free whatever the map says
        r, c = agent_rc
        rad = 1
        trav[max(0, r - rad) : r + rad + 1, max(0, c - rad) : c + rad + 1] = True
        return trav

    def distance_to(self, trav: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return geodesic_distance(trav, goal)

    def distance_to_reach(self, trav: np.ndarray, goal: np.ndarray, agent_rc: tuple[int, int]) -> np.ndarray:
        return distance_to_reach(trav, goal, agent_rc)

    def heading_target(self, dist: np.ndarray, trav: np.ndarray, agent_rc: tuple[int, int],
                       stg: tuple[int, int]) -> tuple[int, int]:
        """The lookahead carrot if the straight line to it stays traversable, else `stg`."""
        far, _ = self.short_term_goal(dist, agent_rc, self.config.lookahead_cells)
        if far == agent_rc or dist[far] >= dist[stg]:
            return stg
        n = 2 * self.config.lookahead_cells
        rr = np.rint(np.linspace(agent_rc[0], far[0], n)).astype(int)
        cc = np.rint(np.linspace(agent_rc[1], far[1], n)).astype(int)
        return far if trav[rr[2:], cc[2:]].all() else stg

    def short_term_goal(self, dist: np.ndarray, agent_rc: tuple[int, int],
                        radius: int | None = None) -> tuple[tuple[int, int], bool]:
        """(stg cell, reached). The stg is the lowest-distance cell within `step_cells` of the agent."""
        r, c = agent_rc
        s = self.config.step_cells if radius is None else radius
        h, w = dist.shape
        if not (0 <= r < h and 0 <= c < w):
            return agent_rc, False
        if dist[r, c] <= self.config.goal_reached_cells:
            return agent_rc, True
        r0, r1, c0, c1 = max(0, r - s), min(h, r + s + 1), max(0, c - s), min(w, c + s + 1)
        patch = dist[r0:r1, c0:c1].copy()
        yy, xx = np.ogrid[r0 - r : r1 - r, c0 - c : c1 - c]
        patch[(yy * yy + xx * xx) > s * s] = np.inf
        k = int(np.argmin(patch))
        if not np.isfinite(patch.flat[k]):
            return agent_rc, False
        pr, pc = divmod(k, patch.shape[1])
        return (r0 + pr, c0 + pc), False


def action_towards(agent_rc: tuple[int, int], heading: float, target_rc: tuple[float, float], turn_deg: float,
                   tolerance_deg: float | None = None) -> Action:
    """Turn until the target is within `tolerance_deg` (default half a turn) of the heading, then step.

    Rows grow with y and columns with x, so atan2(drow, dcol) is the world angle.
    """
    dr = target_rc[0] - agent_rc[0]
    dc = target_rc[1] - agent_rc[1]
    if dr == 0 and dc == 0:
        return Action.TURN_LEFT
    rel = math.atan2(dr, dc) - heading
    rel = (rel + math.pi) % (2 * math.pi) - math.pi
    half = math.radians(turn_deg / 2.0 if tolerance_deg is None else tolerance_deg)
    if rel > half:
        return Action.TURN_LEFT
    if rel < -half:
        return Action.TURN_RIGHT
    return Action.MOVE_FORWARD
