"""Goal localization: cluster the goal category's pixels of a (predicted) label map, rank clusters.

Paper 3.3 / Algorithm 1 (A.2): goal pixels of L^P -> HDBSCAN (min samples N = 5) -> clusters ->
composite score from cluster density (50 %), size (40 %) and distance to the start (10 %) -> the
core of the best cluster is the long-term goal; no valid cluster -> the base strategy acts.

The paper is inconsistent about the score. Its text weights "density", "size" and "distance";
Algorithm 1 writes `0.5 / density + 0.4 size + 0.1 / distance` on raw values, where a pixel count
would swamp the other two terms. We use three normalised terms, each in [0, 1], higher = better:

- density   = member pixels / area of the convex hull of the member pixels (each pixel counted as
              its 1x1 square, so lines and single pixels have a well-defined area). A solid patch
              scores ~1, a ring or a dotted, speckled patch scores low. Reported raw in
              `GoalCandidate.density`; the term is density / max density over the valid clusters.
- size      = member pixels / member pixels of the largest valid cluster.
- distance  = 1 - d / D, with d the Euclidean distance in cells from the reference point (start or
              agent) to the cluster's core point and D the map diagonal: the closest cluster scores
              highest, and the term does not explode near d = 0 as 1/d would. Euclidean, not
              geodesic: the planner's FMM distance is unknown at this stage.

score = (w_density * density + w_size * size + w_distance * distance) / (sum of the weights used).
Without a reference point the distance term is left out (reported as None) and the score is the
weighted mean of the other two, so scores stay in [0, 1] either way.

Clustering details:
- HDBSCAN absorbs far outliers into a cluster's subtree (a stray pixel 30 cells away still
  "belongs" to the nearest blob). Members whose HDBSCAN membership strength is below
  `min_membership` are therefore treated as noise: this is what makes scattered pixels vanish.
- HDBSCAN labels some boundary cells of a solid patch as noise (they all share one core distance).
  Every goal pixel within `attach_radius` cells of a kept member joins that member's cluster, so
  cluster sizes count the whole patch.
- More than `max_points` goal pixels are subsampled (fixed seed, so results are deterministic);
  HDBSCAN's min_cluster_size is scaled by the sampling fraction and the attach radius grows with
  the mean spacing of the sample, then every pixel is assigned as above.
- A cluster is valid when it has at least `min_cluster_size` pixels and a density of at least
  `min_density`. The second test matters because HDBSCAN's membership strength is relative: a
  map of uniformly scattered goal pixels forms one "cluster" whose members are all equally weak.
  None valid -> [].
- The core point is the member pixel nearest the cluster's centroid, so it always lies inside the
  cluster (a centroid of a C-shaped cluster may not).

Probability maps have their own route: localize/probability.py.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import CATEGORY_BASE, Palette, load_palette

NOT_GOAL = -2  # cluster_map value of cells that are not goal pixels
NOISE = -1  # goal pixels that belong to no valid cluster


@dataclass(frozen=True)
class ClusterWeights:
    """Weights of the density / size / distance terms (paper default 0.5 / 0.4 / 0.1)."""

    density: float = 0.5
    size: float = 0.4
    distance: float = 0.1

    def __post_init__(self) -> None:
        values = (self.density, self.size, self.distance)
        if any(not np.isfinite(v) or v < 0 for v in values) or sum(values) <= 0:
            raise PlmdError(
                f"cluster weights must be non-negative numbers with a positive sum, got "
                f"density={self.density}, size={self.size}, distance={self.distance}."
            )

    @classmethod
    def parse(cls, text: str) -> "ClusterWeights":
        """'0.5,0.4,0.1' (density, size, distance) -> ClusterWeights; PlmdError if malformed."""
        parts = [p.strip() for p in str(text).split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) != 3:
            raise PlmdError(
                f"--weights must be three comma-separated numbers DENSITY,SIZE,DISTANCE "
                f"(e.g. 0.5,0.4,0.1), got '{text}'."
            )
        return cls(*values)


@dataclass(frozen=True)
class LocalizeConfig:
    min_samples: int = 5  # HDBSCAN's N (neighbours for the core distance), paper value
    min_cluster_size: int = 10  # pixels; smaller clusters are not valid goals
    min_membership: float = 0.5  # HDBSCAN membership strength below this -> noise
    min_density: float = 0.1  # members / hull area below this -> scattered pixels, not an object
    attach_radius: float = 2.0  # cells; goal pixels this close to a kept member join its cluster
    max_points: int = 3000  # more goal pixels than this are subsampled (seeded) before HDBSCAN
    seed: int = 0


@dataclass
class GoalCandidate:
    """One ranked goal cluster. row/col: its core point (a member pixel) in grid cells."""

    row: int
    col: int
    world_xy: tuple[float, float] | None
    score: float
    terms: dict[str, float | None]
    size: int  # member pixels (probability peaks: the cells within reach)
    density: float  # raw: members / convex-hull area, in (0, 1] (probability peaks: mean goal probability within reach)
    distance: float | None  # cells from the reference point to the core point
    cluster_id: int = 0  # index into LocalizationResult.cluster_map (== rank)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["world_xy"] = list(self.world_xy) if self.world_xy is not None else None
        return d


@dataclass
class LocalizationResult:
    goal: str
    category: int  # 0-based palette index
    goal_pixels: int
    candidates: list[GoalCandidate]
    # (H, W) int32: NOT_GOAL, NOISE, or the rank of the candidate the pixel belongs to.
    cluster_map: np.ndarray = field(repr=False)

    @property
    def best(self) -> GoalCandidate | None:
        return self.candidates[0] if self.candidates else None


def goal_pixel_mask(labels_or_lp: np.ndarray, category: int, threshold: float = 0.5) -> np.ndarray:
    """Goal cells of a label grid (H, W) or of a map tensor / L^P (C, H, W, semantic channels first)."""
    arr = np.asarray(labels_or_lp)
    if arr.ndim == 2:
        if not np.issubdtype(arr.dtype, np.integer):
            raise PlmdError(f"a label grid must hold integers, got dtype {arr.dtype}.")
        return arr == CATEGORY_BASE + category
    if arr.ndim == 3:
        if category >= arr.shape[0]:
            raise PlmdError(f"the map tensor has {arr.shape[0]} channels, too few for category #{category}.")
        return arr[category] > threshold
    raise PlmdError(f"expected a label grid (H, W) or a map tensor (C, H, W), got shape {arr.shape}.")


def _hull_area(rows: np.ndarray, cols: np.ndarray) -> float:
    """Area of the convex hull of the pixels' unit squares (never degenerate: >= 1)."""
    from scipy.spatial import ConvexHull

    corners = np.concatenate(
        [np.stack([rows + dr, cols + dc], axis=1) for dr in (0, 1) for dc in (0, 1)]
    ).astype(np.float64)
    corners = np.unique(corners, axis=0)
    return float(ConvexHull(corners).volume)  # in 2-D, "volume" is the area


def _cluster_points(points: np.ndarray, cfg: LocalizeConfig) -> np.ndarray:
    """HDBSCAN labels of all goal pixels (-1 = noise), subsampling beyond cfg.max_points."""
    from scipy.spatial import cKDTree
    from sklearn.cluster import HDBSCAN

    n = len(points)
    if n > cfg.max_points:
        rng = np.random.default_rng(cfg.seed)
        sample_idx = np.sort(rng.choice(n, size=cfg.max_points, replace=False))
        fraction = cfg.max_points / n
    else:
        sample_idx = np.arange(n)
        fraction = 1.0
    sample = points[sample_idx].astype(np.float64)
    hdb_min_size = max(cfg.min_samples, int(round(cfg.min_cluster_size * fraction)))
    if len(sample) < max(hdb_min_size, cfg.min_samples + 1):
        return np.full(n, NOISE, dtype=np.int64)
    model = HDBSCAN(
        min_cluster_size=hdb_min_size,
        min_samples=cfg.min_samples,
        # One object patch alone in the map must still come out as a cluster.
        allow_single_cluster=True,
        copy=True,
    ).fit(sample)
    sample_labels = model.labels_.copy()
    sample_labels[model.probabilities_ < cfg.min_membership] = NOISE
    kept = sample_labels >= 0
    if not kept.any():
        return np.full(n, NOISE, dtype=np.int64)
    # Attach every goal pixel (sampled or not, noise or not) to the nearest kept member nearby.
    radius = cfg.attach_radius / np.sqrt(fraction)
    tree = cKDTree(sample[kept])
    dist, nearest = tree.query(points.astype(np.float64), k=1, distance_upper_bound=radius + 1e-9)
    labels = np.full(n, NOISE, dtype=np.int64)
    hit = np.isfinite(dist)
    labels[hit] = sample_labels[kept][nearest[hit]]
    return labels


def localize(
    labels_or_lp: np.ndarray,
    palette: Palette | str,
    goal: str,
    reference_rc: tuple[float, float] | None = None,
    weights: ClusterWeights = ClusterWeights(),
    config: LocalizeConfig = LocalizeConfig(),
    grid: GridSpec | None = None,
) -> LocalizationResult:
    """Cluster the goal's pixels and rank the valid clusters; see the module docstring."""
    palette = load_palette(palette)
    category = palette.category_index(goal)
    mask = goal_pixel_mask(labels_or_lp, category)
    return _localize_mask(mask, goal, category, reference_rc, weights, config, grid)


def _localize_mask(mask, goal, category, reference_rc, weights, config, grid) -> LocalizationResult:
    """Cluster the goal pixels `mask` and rank the clusters."""
    h, w = mask.shape
    cluster_map = np.full((h, w), NOT_GOAL, dtype=np.int32)
    rows, cols = np.nonzero(mask)
    points = np.stack([rows, cols], axis=1)
    result = LocalizationResult(goal, category, int(len(points)), [], cluster_map)
    if len(points) < config.min_cluster_size:
        cluster_map[rows, cols] = NOISE
        return result

    point_labels = _cluster_points(points, config)
    cluster_map[rows, cols] = NOISE
    if reference_rc is not None:
        ref = np.asarray(reference_rc, dtype=np.float64)
    diagonal = float(np.hypot(h, w))

    raw = []
    for label in np.unique(point_labels[point_labels >= 0]):
        member = point_labels == label
        size = int(member.sum())
        if size < config.min_cluster_size:
            continue
        r, c = rows[member], cols[member]
        centroid = np.array([r.mean(), c.mean()])
        core = int(np.argmin((r - centroid[0]) ** 2 + (c - centroid[1]) ** 2))
        core_rc = (int(r[core]), int(c[core]))
        density = min(1.0, size / _hull_area(r, c))
        if density < config.min_density:
            continue
        distance = None if reference_rc is None else float(np.hypot(*(np.asarray(core_rc) - ref)))
        raw.append((member, core_rc, size, density, distance))
    if not raw:
        return result

    max_size = max(x[2] for x in raw)
    max_density = max(x[3] for x in raw)
    used = weights.density + weights.size + (weights.distance if reference_rc is not None else 0.0)
    scored = []
    for member, core_rc, size, density, distance in raw:
        terms: dict[str, float | None] = {
            "density": density / max_density,
            "size": size / max_size,
            "distance": None if distance is None else max(0.0, 1.0 - distance / diagonal),
        }
        total = weights.density * terms["density"] + weights.size * terms["size"]
        if terms["distance"] is not None:
            total += weights.distance * terms["distance"]
        score = total / used if used > 0 else 0.0
        scored.append((score, size, core_rc, member, density, distance, terms))
    # Ties: larger cluster first, then top-left core point, so the order is deterministic.
    scored.sort(key=lambda s: (-s[0], -s[1], s[2]))

    for rank, (score, size, core_rc, member, density, distance, terms) in enumerate(scored):
        cluster_map[rows[member], cols[member]] = rank
        world = grid.cell_to_world(*core_rc) if grid is not None else None
        result.candidates.append(
            GoalCandidate(
                row=core_rc[0],
                col=core_rc[1],
                world_xy=world,
                score=float(score),
                terms={k: (None if v is None else float(v)) for k, v in terms.items()},
                size=size,
                density=float(density),
                distance=distance,
                cluster_id=rank,
            )
        )
    return result


def localize_goal(
    labels_or_lp: np.ndarray,
    palette: Palette | str,
    goal: str,
    reference_rc: tuple[float, float] | None = None,
    weights: ClusterWeights = ClusterWeights(),
    min_cluster_size: int = LocalizeConfig.min_cluster_size,
    grid: GridSpec | None = None,
    config: LocalizeConfig | None = None,
) -> list[GoalCandidate]:
    """Ranked goal candidates (best first); [] when no valid cluster exists (the caller's cue
    to fall back to its own exploration)."""
    cfg = config or LocalizeConfig(min_cluster_size=min_cluster_size)
    return localize(labels_or_lp, palette, goal, reference_rc, weights, cfg, grid).candidates
