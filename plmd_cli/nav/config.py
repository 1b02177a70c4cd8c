"""Every navigation setting, as frozen dataclasses that check themselves (the CLI maps flags here).

NavConfig is what one episode needs (task rules, agent behaviour, the strategy's knobs);
AssistConfig is the PLMD plug-in's (None = no PLMD). Both are recorded in run.json, so a run
folder says exactly how its numbers were made.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from plmd_cli.core.errors import PlmdError
from plmd_cli.mapping.explore import ExploreConfig
from plmd_cli.mapping.mapper import MapperConfig
from plmd_cli.nav.plugin_options import BELIEFS, DEFAULT_BELIEF, DEFAULT_GOAL, GOAL_RULES, default_diffuse

TASKS = ("on", "iin", "mron")
# HM3D ObjectNav's six goal categories, by their HM3D names; the palette's aliases map them
# (sofa -> couch, plant -> potted plant, tv_monitor -> tv).
HM3D_GOALS = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
# The shipped model is trained on procedural houses with seeds 0..419; navigation houses must not
# be among them, or PLMD would be completing maps it has memorised.
TRAINING_HOUSE_SEEDS = range(0, 420)
HELD_OUT_HOUSES = tuple(range(5000, 5020))


def _bad(msg: str) -> None:
    raise PlmdError(msg)


@dataclass(frozen=True)
class PriorConfig:
    """L3MVN / OpenFMNav skeleton: which frontier pieces are scored, and when."""

    every: int = 25  # global step: steps between decisions
    min_piece_cells: int = 5  # frontier pieces larger than 4 cells
    min_distance_m: float = 0.5  # path distance band of the pieces considered
    max_distance_m: float = 5.0
    top_pieces: int = 4  # the largest pieces in the band are scored
    context_radius_m: float = 4.0  # categories within this distance of a piece's centroid
    clear_margin: float = 0.1  # the best piece wins only this far above the runner-up

    def __post_init__(self) -> None:
        if self.every < 1 or self.min_piece_cells < 1 or self.top_pieces < 1:
            _bad("prior: every, min_piece_cells and top_pieces must be at least 1.")
        if not 0 <= self.min_distance_m < self.max_distance_m or self.context_radius_m <= 0:
            _bad("prior: need 0 <= min_distance_m < max_distance_m and context_radius_m > 0.")
        if not 0 <= self.clear_margin <= 1:
            _bad(f"prior: clear_margin must lie in [0, 1] (got {self.clear_margin}).")


@dataclass(frozen=True)
class McoConfig:
    """MCoCoNav skeleton: team decisions on the merged map."""

    every: int = 25
    keep_distance_m: float = 1.25  # a robot keeps its frontier while farther than this from it
    distance_weight: float = 0.5  # score = P(goal | context) - weight * path distance / map diagonal
    min_piece_cells: int = 5
    context_radius_m: float = 4.0

    def __post_init__(self) -> None:
        if self.every < 1 or self.min_piece_cells < 1:
            _bad("mcoconav: every and min_piece_cells must be at least 1.")
        if self.keep_distance_m < 0 or self.distance_weight < 0 or self.context_radius_m <= 0:
            _bad("mcoconav: keep_distance_m and distance_weight must be >= 0, context_radius_m > 0.")


@dataclass(frozen=True)
class IinConfig:
    """Instance-image matching (ORB + ratio test + colour check + RANSAC homography inliers).

    Thresholds calibrated on training houses 300-303 (benchmarks/navigate.py --calibrate-iin, in
    docs/navigate/iin-calibration.json): views from near the goal camera give a median of 22
    inliers (75th percentile 56), views of other instances of the goal's category a 95th
    percentile of 8 and a 99th of 23, hence strong 20 / medium 10 / weak 4, and evidence from two
    frames before a goal is confirmed (strategies/iin.py). A quarter of the near views see another
    face of the object and give 4 or fewer, which is why a weak match rejects only after
    `weak_views` views at close range.
    """

    explorer: str = "fbe"  # fbe | prior
    strong_inliers: int = 20  # confirms the instance
    medium_inliers: int = 10  # approach the matched pixels and look again
    weak_inliers: int = 4  # below this at close range counts against the object in view
    weak_views: int = 3  # ... and this many such views reject it
    close_m: float = 1.5  # "close range": median depth of the candidate's pixels
    min_category_pixels: int = 40  # the goal category must cover this much of the view to be matched
    ratio: float = 0.9  # Lowe's ratio test (the colour check does most of the filtering)
    features: int = 1000  # ORB keypoints per image (on the 2x upsampled frame)

    def __post_init__(self) -> None:
        if self.explorer not in ("fbe", "prior"):
            _bad(f"--iin-explorer must be fbe or prior (got {self.explorer!r}).")
        if not 0 <= self.weak_inliers <= self.medium_inliers <= self.strong_inliers:
            _bad("iin thresholds must satisfy 0 <= weak <= medium <= strong inliers.")
        if not 0 < self.ratio < 1 or self.features < 10 or self.close_m <= 0 or self.min_category_pixels < 1:
            _bad("iin: ratio must lie in (0, 1), features >= 10, close_m > 0, min_category_pixels >= 1.")
        if self.weak_views < 1:
            _bad("iin: weak_views must be at least 1.")


@dataclass(frozen=True)
class NavConfig:
    task: str = "on"
    strategy: str = "fbe"
    max_steps: int = 500  # per robot; STOP counts as a step (habitat)
    # To the nearest goal view point (view points lie within 1.0 m of the goal and see it); 0.2 m is
    # the paper's ON rule (A.3) and covers the 5 cm grid's rounding that a 0.1 m rule would not.
    success_distance_m: float = 0.2
    stop_radius_m: float = 0.6  # the agent walks to within this of the mapped goal, then stops
    goal_min_cells: int = 4  # a mapped goal blob smaller than this is not trusted
    goal_max_steps: int = 120  # steps in a row on mapped goals before they are ruled out
    verify_stop: bool = True  # STOP only after the goal category was in view in 2 of up to 4 looks
    verify_min_pixels: int = 20
    reject_radius_m: float = 0.5  # around goal cells ruled out by a look or a failed approach
    semantics: str = "noisy"  # noisy (the segmentation stand-in) | gt
    palette: str = "plmd"
    video_every: int = 4  # steps between video frames
    mapper: MapperConfig = field(default_factory=MapperConfig)
    explore: ExploreConfig = field(default_factory=ExploreConfig)
    prior: PriorConfig = field(default_factory=PriorConfig)
    mco: McoConfig = field(default_factory=McoConfig)
    iin: IinConfig = field(default_factory=IinConfig)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            _bad(f"--task must be one of {', '.join(TASKS)} (got {self.task!r}).")
        if self.max_steps < 1:
            _bad(f"--max-steps must be at least 1 (got {self.max_steps}).")
        if self.success_distance_m < 0 or self.stop_radius_m <= 0 or self.reject_radius_m < 0:
            _bad("--success-distance must be >= 0 and the stop radius > 0.")
        if min(self.goal_min_cells, self.goal_max_steps, self.verify_min_pixels, self.video_every) < 1:
            _bad("goal_min_cells, goal_max_steps, verify_min_pixels and video_every must be at least 1.")
        if self.semantics not in ("noisy", "gt"):
            _bad(f"--semantics must be 'noisy' or 'gt' (got {self.semantics!r}).")

    def to_dict(self) -> dict:
        return asdict(self)




@dataclass(frozen=True)
class AssistConfig:
    """The PLMD plug-in: Diffuse@[start, every], completion, localization, goal hand-over.

    The defaults are the product's (plmd_cli.nav.plugin_options); the paper's plug-in is
    goal="candidate", belief="chain" (Diffuse@[100, 50]).
    `goal` says how the belief steers the robot: "candidate" (the paper's: the best cluster of the
    goal probabilities becomes a goal that outranks exploration until reached), "frontier" (the
    frontier with the most goal probability per metre behind it replaces the strategy's frontier
    choice, plmd_cli.nav.belief) or "blend" (that share averaged with the strategy's own score,
    for strategies that score frontiers: prior, mcoconav; fbe has no score, so blend = frontier).
    `belief`: "chain" runs the two chains for a sample (the paper's); "first-step" reads the goal
    probabilities and the most likely map from the first reverse step alone (one call of each
    network): the same probabilities, without the sample navigation does not need."""

    checkpoint: str
    goal: str = DEFAULT_GOAL
    belief: str = DEFAULT_BELIEF
    diffuse: tuple[int, int] | None = None  # global steps: first completion, then every (None: default_diffuse(belief))
    steps: int | None = None  # reverse sampling steps (None: the checkpoint's default steps, else its T)
    samples: int = 1
    clustering: bool = True  # False: every probable goal pixel is a goal (the paper's "w/o clustering")
    image_replacement: bool = False  # the base strategy reads the completed map wherever its own is unknown
    weights: tuple[float, float, float] = (0.5, 0.4, 0.1)  # cluster density / size / distance
    min_goal_pixels: int = 10  # without clustering: fewer predicted goal pixels than this is no goal
    candidate_radius_m: float = 0.5  # reaching within this of a cluster core resolves the candidate
    reject_radius_m: float = 1.0  # a candidate found empty rules out this much around its core
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.goal not in GOAL_RULES:
            _bad(f"--plmd-goal must be one of {', '.join(GOAL_RULES)} (got {self.goal!r}).")
        if self.belief not in BELIEFS:
            _bad(f"--plmd-belief must be one of {', '.join(BELIEFS)} (got {self.belief!r}).")
        if self.belief != "chain" and self.samples != 1:
            _bad("--plmd-samples needs --plmd-belief chain: only the chain draws samples.")
        if self.belief == "uniform" and self.goal == "candidate":
            _bad("--plmd-belief uniform is the frontier rule's control; it makes no goal candidate (use --plmd-goal frontier).")
        if self.goal != "candidate" and not self.clustering:
            _bad("--no-clustering is an ablation of the goal candidate; add --plmd-goal candidate.")
        if self.diffuse is None:
            object.__setattr__(self, "diffuse", default_diffuse(self.belief))
        start, every = self.diffuse
        if start < 0 or every < 1:
            _bad(f"--diffuse must be START,EVERY with START >= 0 and EVERY >= 1 (got {start},{every}).")
        if self.steps is not None and self.steps < 1:
            _bad(f"--diffuse-steps must be at least 1 (got {self.steps}).")
        if self.samples < 1 or self.min_goal_pixels < 1:
            _bad("--plmd-samples and min_goal_pixels must be at least 1.")
        if self.candidate_radius_m <= 0 or self.reject_radius_m < 0:
            _bad("candidate_radius_m must be > 0 and reject_radius_m >= 0.")
        from plmd_cli.localize import ClusterWeights

        ClusterWeights(*self.weights)  # one sentence if they are negative or sum to zero

    def due(self, step: int) -> bool:
        start, every = self.diffuse
        return step >= start and (step - start) % every == 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["diffuse"] = list(self.diffuse)
        d["weights"] = list(self.weights)
        return d
