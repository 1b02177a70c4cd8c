"""Goal localization: HDBSCAN clusters of the goal's pixels in a (predicted) label map, ranked."""

from plmd_cli.localize.cluster import (
    ClusterWeights,
    GoalCandidate,
    LocalizationResult,
    LocalizeConfig,
    ProbabilityConfig,
    goal_pixel_mask,
    localize,
    localize_goal,
    localize_probability,
    probable_goal_pixels,
)

__all__ = [
    "ClusterWeights", "GoalCandidate", "LocalizationResult", "LocalizeConfig", "ProbabilityConfig",
    "goal_pixel_mask", "localize", "localize_goal", "localize_probability", "probable_goal_pixels",
]
