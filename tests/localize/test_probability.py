"""Goal localization from probability maps: the place with the most goal probability within reach."""

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import load_palette
from plmd_cli.localize import (
    ClusterWeights,
    ProbabilityConfig,
    localize_probability,
    reach_mass,
)
from plmd_cli.mapping.disc import disk

PAL = load_palette("plmd")
K = PAL.category_index("bed")
MPP = 0.1  # 1 m = 10 cells


def test_a_small_sure_blob_beats_a_large_doubtful_region_and_a_stack_works_like_one_map():
    prob = np.zeros((PAL.n, 80, 80), np.float32)
    prob[K, 10:40, 10:40] = 0.05  # a large region where a bed is possible ...
    prob[K, 60:66, 60:66] = 0.9  # ... and a small one where it is almost sure
    best = localize_probability(prob, PAL, "bed", metres_per_pixel=MPP).best
    assert best is not None and 58 <= best.row <= 68 and 58 <= best.col <= 68
    assert localize_probability(prob[K], PAL, "bed", metres_per_pixel=MPP).best == best


def test_the_most_probability_within_reach_beats_the_single_most_likely_cell():
    p = np.zeros((80, 80), np.float32)
    p[10, 10] = 0.95  # one confident cell ...
    p[50:60, 50:60] = 0.3  # ... against a patch that holds 30 expected goal cells
    res = localize_probability(p, PAL, "bed", metres_per_pixel=MPP)
    assert 50 <= res.best.row < 60 and 50 <= res.best.col < 60
    assert res.best.density == pytest.approx(float(p[50:60, 50:60].sum()) / disk(10).sum(), rel=1e-5)


def test_candidates_are_distinct_places_ranked_by_mass_then_distance():
    p = np.zeros((100, 100), np.float32)
    p[20:24, 20:24] = 0.8
    p[70:74, 70:74] = 0.8
    res = localize_probability(p, PAL, "bed", metres_per_pixel=MPP)
    assert len(res.candidates) >= 2
    a, b = res.candidates[:2]
    assert np.hypot(a.row - b.row, a.col - b.col) > 2 * 10  # the second peak is another place
    assert res.cluster_map[a.row, a.col] == 0 and res.cluster_map[b.row, b.col] == 1
    # Equal mass: the one nearer the robot wins through the distance weight.
    near_second = localize_probability(p, PAL, "bed", reference_rc=(90, 90), metres_per_pixel=MPP)
    assert near_second.best.row >= 60 and near_second.best.col >= 60
    near_first = localize_probability(p, PAL, "bed", reference_rc=(0, 0), metres_per_pixel=MPP)
    assert near_first.best.row < 40 and near_first.best.col < 40
    # Without a distance weight the robot's position changes nothing.
    no_dist = localize_probability(p, PAL, "bed", reference_rc=(90, 90), weights=ClusterWeights(0.5, 0.5, 0.0),
                                   metres_per_pixel=MPP)
    assert no_dist.best.terms["mass"] == 1.0 and no_dist.best.score == pytest.approx(1.0)


def test_nothing_likely_means_no_goal_and_a_missing_scale_is_one_clear_error():
    assert localize_probability(np.zeros((80, 80), np.float32), PAL, "bed", metres_per_pixel=MPP).candidates == []
    # Below the floor nothing is a goal, however flat the map.
    flat = np.full((80, 80), 0.01, np.float32)
    assert localize_probability(flat, PAL, "bed", metres_per_pixel=MPP).candidates == []
    assert localize_probability(flat, PAL, "bed", metres_per_pixel=MPP,
                                prob=ProbabilityConfig(floor=0.005)).candidates != []
    always_guess = ProbabilityConfig(floor=0.0)
    assert localize_probability(np.zeros((80, 80), np.float32), PAL, "bed", metres_per_pixel=MPP,
                                prob=always_guess).candidates == []  # zero everywhere: still no goal
    with pytest.raises(PlmdError, match="map scale"):
        localize_probability(flat, PAL, "bed")
    with pytest.raises(PlmdError, match="too few"):
        localize_probability(np.zeros((2, 8, 8), np.float32), PAL, "bed", metres_per_pixel=MPP)


def test_reach_mass_is_the_disc_sum_and_zero_beyond_the_border():
    rng = np.random.default_rng(0)
    p = rng.random((30, 30)).astype(np.float32)
    m = reach_mass(p, 3)
    d = disk(3)
    assert m[15, 15] == pytest.approx(float(p[12:19, 12:19][d].sum()), rel=1e-5)
    assert m[0, 0] == pytest.approx(float(p[0:4, 0:4][d[3:, 3:]].sum()), rel=1e-5)
