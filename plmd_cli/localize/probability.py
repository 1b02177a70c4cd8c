"""Goal localization from a per-category probability map: the places most likely to hold the goal.

A completion commits to one layout, and the goal object in it is one guess among many; a
per-category probability map (a categorical head's softmax, the frequency of the category over K
completions, a oneshot net's softmax) says where the goal is likely over all of them. Where should
a robot go, given that map? It succeeds when it ends within a radius r of the goal (1 m, the goal
hit of `plmd evaluate` and ObjectNav's success distance), so the best single place is the cell
whose disc of radius r holds the most goal probability: the expected number of goal cells within
reach. `localize_probability` convolves the map with that disc and returns its peaks, best first;
each next peak lies at least 2 r from the ones before, so the candidates are different places.

Why not cluster the probable pixels (the label-map route, cluster.py)? A probability map is soft:
thresholding it at a share of its maximum and ranking HDBSCAN clusters by density and size keeps
the shape of the most confident blob, not the place with the most probability nearby. On the 371
goal trials of the 456 held-out val pairs (runs/data-h60, the shipped checkpoints) the best
candidate hits the goal in 0.194 (PLMD) / 0.181 (oneshot) of the trials this way, against 0.089 /
0.135 for the clusters and 0.137 / 0.148 for the argmax of the Gaussian-smoothed map (chance 0.086).

Ranking: with a reference point (the robot), the distance term of ClusterWeights keeps its share
of the weights (0.1 of 1.0 by default) and the expected mass, normalised by the best candidate's,
takes the rest (the density and size shares: for a probability map, both are the mass). Without
a reference point the mass alone ranks. A map whose best disc holds a mean goal probability under
`floor` has no goal: the caller's base strategy decides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import Palette, load_palette
from plmd_cli.localize.cluster import (
    NOT_GOAL,
    ClusterWeights,
    GoalCandidate,
    LocalizationResult,
)
from plmd_cli.mapping.disc import disk, stamp_disc


@dataclass(frozen=True)
class ProbabilityConfig:
    radius_m: float = 1.0  # the success radius: a candidate scores the probability within it
    floor: float = 0.02  # a disc with a lower mean goal probability is no candidate (0: always guess)
    max_candidates: int = 5
    smooth_cells: float = 2.0  # probable_goal_pixels only (the "w/o clustering" ablation) ...
    relative: float = 0.5  # ... its pixels: smoothed probability >= relative x its maximum


def reach_mass(probability: np.ndarray, radius_cells: int) -> np.ndarray:
    """(H, W): the goal probability summed over each cell's disc of `radius_cells` (zero outside
    the map), i.e. the expected number of goal cells within reach of that cell."""
    import cv2

    kernel = disk(radius_cells).astype(np.float32)
    p = np.ascontiguousarray(probability, dtype=np.float32)
    return cv2.filter2D(p, -1, kernel, borderType=cv2.BORDER_CONSTANT)


def localize_probability(
    probability: np.ndarray,
    palette: Palette | str,
    goal: str,
    reference_rc: tuple[float, float] | None = None,
    weights: ClusterWeights = ClusterWeights(),
    grid: GridSpec | None = None,
    prob: ProbabilityConfig = ProbabilityConfig(),
    metres_per_pixel: float | None = None,
) -> LocalizationResult:
    """Localize `goal` from its probability map (H, W) in [0, 1], or from a per-category stack
    (n, H, W) in palette order. The map scale comes from `grid` or `metres_per_pixel`."""
    palette = load_palette(palette)
    category = palette.category_index(goal)
    p = np.asarray(probability, dtype=np.float32)
    if p.ndim == 3:
        if category >= p.shape[0]:
            raise PlmdError(f"the probability stack has {p.shape[0]} channels, too few for category #{category}.")
        p = p[category]
    if p.ndim != 2:
        raise PlmdError(f"expected a probability map (H, W) or a stack (n, H, W), got shape {p.shape}.")
    scale = grid.metres_per_pixel if grid is not None else metres_per_pixel
    if scale is None or not scale > 0:
        raise PlmdError("localizing from probabilities needs the map scale (a grid or metres_per_pixel).")
    radius = max(1, int(round(prob.radius_m / scale)))
    disc_cells = float(disk(radius).sum())
    peaks = _reach_peaks(np.clip(p, 0.0, 1.0), radius, disc_cells, prob)

    cluster_map = np.full(p.shape, NOT_GOAL, dtype=np.int32)
    result = LocalizationResult(goal, category, 0, [], cluster_map)
    if not peaks:
        return result
    best = peaks[0][2]
    share_d = weights.distance / (weights.density + weights.size + weights.distance) if reference_rc is not None else 0.0
    diagonal = float(np.hypot(*p.shape))
    scored = []
    for row, col, value in peaks:
        distance = None if reference_rc is None else float(np.hypot(row - reference_rc[0], col - reference_rc[1]))
        terms = {"mass": value / best, "distance": None if distance is None else max(0.0, 1.0 - distance / diagonal)}
        score = (1.0 - share_d) * terms["mass"] + share_d * (terms["distance"] or 0.0)
        scored.append((score, row, col, value, distance, terms))
    scored.sort(key=lambda s: (-s[0], -s[3], s[1], s[2]))  # ties: more mass, then top-left
    for rank, (score, row, col, value, distance, terms) in enumerate(scored):
        stamp_disc(cluster_map, (row, col), radius, rank)  # peaks lie 2 r apart: discs never overlap
        result.candidates.append(GoalCandidate(
            row=row, col=col, world_xy=grid.cell_to_world(row, col) if grid is not None else None,
            score=float(score), terms=terms, size=int((cluster_map == rank).sum()),
            density=value / disc_cells, distance=distance, cluster_id=rank))
    result.goal_pixels = int((cluster_map != NOT_GOAL).sum())
    return result


def _reach_peaks(p: np.ndarray, radius: int, disc_cells: float, prob: ProbabilityConfig) -> list[tuple[int, int, float]]:
    """(row, col, expected goal cells within reach) of the best places, best first, each more
    than 2 radii from the ones before; none whose disc's mean probability is under prob.floor."""
    from scipy import ndimage

    mass = reach_mass(p, radius)
    # Every cell whose disc covers a whole blob has the same mass: among those, the tiny second
    # term picks the one nearest the blob's middle, where a robot should head.
    open_ = mass + 1e-3 * ndimage.gaussian_filter(p, radius / 2)
    peaks = []
    while len(peaks) < prob.max_candidates:
        rc = np.unravel_index(int(np.argmax(open_)), open_.shape)
        value = float(mass[rc])
        if not np.isfinite(open_[rc]) or value <= 0 or value / disc_cells < prob.floor:
            break
        peaks.append((int(rc[0]), int(rc[1]), value))
        stamp_disc(open_, rc, 2 * radius, -np.inf)  # the next candidate is another place
    return peaks


def probable_goal_pixels(probability: np.ndarray, prob: ProbabilityConfig = ProbabilityConfig()):
    """The goal pixels of a probability map (H, W) for the "w/o clustering" ablation: its smoothed
    value at least `relative` x its maximum and at least `floor`. Returns (mask, smoothed map)."""
    from scipy import ndimage

    p = np.asarray(probability, dtype=np.float32)
    smooth = ndimage.gaussian_filter(p, prob.smooth_cells) if prob.smooth_cells > 0 else p
    top = float(smooth.max()) if smooth.size else 0.0
    mask = (smooth >= max(prob.relative * top, prob.floor)) if top > 0 else np.zeros(p.shape, bool)
    return mask, smooth
