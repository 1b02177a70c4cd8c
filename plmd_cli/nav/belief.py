"""From a goal belief to frontier values: how much of the goal's probability each frontier opens,
and at what cost.

The PLMD completion gives every unknown cell a probability of holding the goal. A frontier is
worth what lies behind it, so each unknown cell is handed to the frontier through which the
robot's shortest path to it first enters unknown space:

- a multi-source Dijkstra on a coarse grid (COARSE cells = 20 cm at 5 cm cells) of the unknown
  cells; each frontier piece is one source, started at the robot's path distance to the piece over
  known floor (the planner's geodesic field); through unknown space a step costs its length where
  the belief's most likely label is passable and BLOCKED_COST times that where it is a wall or an
  object (the belief's walls are guesses: dearer, not impassable);
- mass_k: the goal probability of the cells whose path enters through piece k;
- cost_k: the mass-weighted mean path length to those cells, in metres;
- value_k = mass_k / (cost_k + C0_M).

The ratio is the classic optimal-search order: searching places in decreasing p / c (probability
of finding the goal there over the cost of looking) minimises the expected cost of the search
(Stone, "Theory of Optimal Search"); learning-augmented frontier planning (Stein, Bradley and Roy,
"Learning over Subgoals", CoRL 2018) ranks frontiers by the same two quantities. C0_M = 1 m keeps
a frontier at the robot's feet from dividing by nearly zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

COARSE = 4  # fine cells per coarse cell side
BLOCKED_COST = 4.0  # cost factor of a step through a cell the belief calls blocked
C0_M = 1.0  # metres added to every frontier's cost
_NEIGHBOURS = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, 2**0.5), (1, -1, 2**0.5))


@dataclass(frozen=True)
class FrontierValue:
    piece: int  # index into the pieces given
    mass: float  # goal probability behind it
    cost_m: float  # mass-weighted mean path length from the robot, metres
    value: float  # mass / (cost_m + C0_M)
    cell: tuple[int, int]  # full-grid cell of the piece to head for (the closest one)


def _coarse(a: np.ndarray, f: int) -> np.ndarray:
    """Sums over f x f blocks (the grid padded with zeros to a multiple of f)."""
    h, w = a.shape
    H, W = -(-h // f), -(-w // f)
    pad = np.zeros((H * f, W * f), dtype=np.float64)
    pad[:h, :w] = a
    blocks = pad.reshape(H, f, W, f)
    return blocks.sum(axis=(1, 3))


def _shifted_pair(a: np.ndarray, dr: int, dc: int) -> tuple[np.ndarray, np.ndarray]:
    """(a[i, j], a[i + dr, j + dc]) over every (i, j) where both lie inside a (dr >= 0)."""
    H, W = a.shape
    j0, j1 = max(0, -dc), W - max(0, dc)
    return a[: H - dr, j0:j1], a[dr:, j0 + dc : j1 + dc]


def frontier_values(pieces: list[np.ndarray], reach: list[np.ndarray], goal_p: np.ndarray, unknown: np.ndarray,
                    blocked: np.ndarray, metres_per_cell: float, min_reach_cells: float = 0.0) -> list[FrontierValue]:
    """The value of each frontier piece (see the module docstring).

    pieces: (K_i, 2) full-grid cells of each piece; reach: the robot's path distance (cells) to each
    of those cells (inf where unreachable); goal_p: (H, W) goal probability; unknown: (H, W) cells
    the robot has not seen (only their probability counts); blocked: (H, W) cells the belief calls
    wall or object. Pieces the robot cannot reach get no entry. `min_reach_cells`: the cell to head
    for is the closest one at least this far, where the piece has one (FBE's blind ring)."""
    f = COARSE
    p = np.where(unknown, goal_p, 0.0)
    mass = _coarse(p, f)
    unknown_cells = _coarse(unknown.astype(np.float64), f)
    node_of = unknown_cells > 0
    blocked_share = _coarse((blocked & unknown).astype(np.float64), f) / np.maximum(unknown_cells, 1.0)
    factor = np.where(blocked_share > 0.5, BLOCKED_COST, 1.0)
    H, W = node_of.shape
    ids = np.full((H, W), -1, dtype=np.int64)
    n_cells = int(node_of.sum())
    ids[node_of] = np.arange(n_cells)
    rows, cols, wts = [], [], []
    for dr, dc, length in _NEIGHBOURS:  # cell <-> cell, both ways (dr >= 0 covers every pair once)
        a, b = _shifted_pair(ids, dr, dc)
        fa, fb = _shifted_pair(factor, dr, dc)
        ok = (a >= 0) & (b >= 0)
        w = (length * f * 0.5 * (fa + fb))[ok]
        rows += [a[ok], b[ok]]
        cols += [b[ok], a[ok]]
        wts += [w, w]
    kept = []  # (piece index, its source node)
    for k, (cells, d) in enumerate(zip(pieces, reach)):
        finite = np.isfinite(d)
        if not finite.any():
            continue
        src = n_cells + len(kept)
        kept.append(k)
        cr, cc = cells[finite, 0] // f, cells[finite, 1] // f
        for dr in (-1, 0, 1):  # a frontier cell opens its own coarse cell and the ones around it
            for dc in (-1, 0, 1):
                r, c = np.clip(cr + dr, 0, H - 1), np.clip(cc + dc, 0, W - 1)
                target = ids[r, c]
                ok = target >= 0
                rows.append(np.full(int(ok.sum()), src))
                cols.append(target[ok])
                wts.append(d[finite][ok] + f * (abs(dr) + abs(dc)) * 0.5)
    if not kept or n_cells == 0:
        return []
    n = n_cells + len(kept)
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    # a coo matrix sums duplicate entries: keep the cheapest edge of each pair instead
    order = np.lexsort((w, c, r))
    r, c, w = r[order], c[order], w[order]
    first = np.ones(len(r), dtype=bool)
    first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    graph = coo_matrix((np.maximum(w[first], 1e-6), (r[first], c[first])), shape=(n, n)).tocsr()
    dist, _pred, source = dijkstra(graph, directed=True, indices=np.arange(n_cells, n), min_only=True,
                                   return_predecessors=True)
    m = mass[node_of]  # per cell node, in ids order (row-major, as np.arange over node_of)
    dist, source = dist[:n_cells], source[:n_cells]
    out = []
    for j, k in enumerate(kept):
        mine = (source == n_cells + j) & np.isfinite(dist)
        mk = float(m[mine].sum())
        cost = float((m[mine] * dist[mine]).sum() / mk) * metres_per_cell if mk > 0 else float("inf")
        cells, d = pieces[k], reach[k]
        far = np.isfinite(d) & (d >= min_reach_cells)
        pick = np.where(far if far.any() else np.isfinite(d), d, np.inf)
        i = int(np.argmin(pick))
        out.append(FrontierValue(k, mk, cost, mk / (cost + C0_M) if mk > 0 else 0.0,
                                 (int(cells[i, 0]), int(cells[i, 1]))))
    return out


def best(values: list[FrontierValue], allowed=None) -> FrontierValue | None:
    """The highest-valued piece (of those `allowed`, by piece index), or None when no piece has mass."""
    pool = [v for v in values if v.mass > 0 and (allowed is None or v.piece in allowed)]
    return max(pool, key=lambda v: v.value) if pool else None


def shares(values: list[FrontierValue]) -> dict[int, float]:
    """Each piece's share of the mass behind all pieces (for blending with another score)."""
    total = sum(v.mass for v in values)
    return {v.piece: (v.mass / total if total > 0 else 0.0) for v in values}
