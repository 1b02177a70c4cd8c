"""Goal localization: HDBSCAN clusters of the goal's pixels in a (predicted) label map, ranked
(cluster.py, the paper's route), or the most likely places of a probability map (probability.py)."""

from plmd_cli.localize.cluster import (
    ClusterWeights,
    GoalCandidate,
    LocalizationResult,
    LocalizeConfig,
    goal_pixel_mask,
    localize,
    localize_goal,
)
from plmd_cli.localize.probability import (
    ProbabilityConfig,
    localize_probability,
    probable_goal_pixels,
    reach_mass,
)

__all__ = [
    "ClusterWeights", "GoalCandidate", "LocalizationResult", "LocalizeConfig", "ProbabilityConfig",
    "goal_pixel_mask", "localize", "localize_goal", "localize_probability", "probable_goal_pixels", "reach_mass",
]
