"""Goal clustering and scoring on synthetic label grids with known answers."""

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import CATEGORY_BASE, FREE, load_palette
from plmd_cli.localize import ClusterWeights, LocalizeConfig, localize, localize_goal

PAL = load_palette("plmd")


def label(name):
    return CATEGORY_BASE + PAL.category_index(name)


def disk(grid, row, col, radius, value):
    yy, xx = np.mgrid[: grid.shape[0], : grid.shape[1]]
    grid[(yy - row) ** 2 + (xx - col) ** 2 <= radius**2] = value


def free_map(n=96):
    return np.full((n, n), FREE, dtype=np.int16)


def test_dominant_cluster_wins_and_scattered_pixels_are_ignored():
    g = free_map()
    disk(g, 30, 30, 9, label("bed"))  # ~250 px
    disk(g, 75, 70, 3, label("bed"))  # ~29 px
    rng = np.random.default_rng(3)
    scatter = rng.integers(0, 96, size=(30, 2))
    far = np.hypot(scatter[:, 0] - 30, scatter[:, 1] - 30) > 14
    far &= np.hypot(scatter[:, 0] - 75, scatter[:, 1] - 70) > 7
    scatter = scatter[far]
    g[scatter[:, 0], scatter[:, 1]] = label("bed")

    res = localize(g, PAL, "bed")
    assert len(res.candidates) == 2
    best = res.candidates[0]
    assert np.hypot(best.row - 30, best.col - 30) <= 1.5
    assert g[best.row, best.col] == label("bed")  # the core point lies inside the cluster
    assert best.size == int((res.cluster_map == 0).sum())
    assert 240 <= best.size <= 260  # the whole disk, boundary pixels included
    # Every isolated pixel was rejected as noise, not absorbed by a cluster.
    assert (res.cluster_map[scatter[:, 0], scatter[:, 1]] == -1).all()


def test_only_scattered_pixels_give_no_candidate():
    g = free_map()
    rng = np.random.default_rng(0)
    pts = rng.choice(96 * 96, size=25, replace=False)
    g.reshape(-1)[pts] = label("chair")
    assert localize_goal(g, PAL, "chair") == []


def test_empty_map_and_absent_goal_give_empty_result():
    assert localize_goal(np.zeros((32, 32), np.int16), PAL, "bed") == []
    g = free_map(32)
    disk(g, 10, 10, 4, label("chair"))
    assert localize_goal(g, PAL, "bed") == []


def test_min_cluster_size_filters_small_clusters():
    g = free_map(64)
    disk(g, 20, 20, 3, label("toilet"))  # 29 px
    assert len(localize_goal(g, PAL, "toilet", min_cluster_size=10)) == 1
    assert localize_goal(g, PAL, "toilet", min_cluster_size=40) == []


def two_clusters():
    """A: large but sparse (checkerboard square), far from the start. B: small, solid, near it."""
    g = free_map(96)
    yy, xx = np.mgrid[:96, :96]
    a = (yy >= 10) & (yy < 40) & (xx >= 10) & (xx < 40) & ((yy + xx) % 2 == 0)  # 450 px, density 0.5
    g[a] = label("bed")
    disk(g, 80, 80, 5, label("bed"))  # ~81 px, density ~0.9
    return g


def test_weights_change_the_ranking():
    g = two_clusters()
    start = (90, 90)
    by_size = localize_goal(g, PAL, "bed", start, ClusterWeights(0.1, 0.8, 0.1))
    by_density = localize_goal(g, PAL, "bed", start, ClusterWeights(0.8, 0.1, 0.1))
    by_distance = localize_goal(g, PAL, "bed", (5, 5), ClusterWeights(0.1, 0.1, 0.8))
    by_distance_far = localize_goal(g, PAL, "bed", (90, 90), ClusterWeights(0.0, 0.0, 1.0))
    assert len(by_size) == len(by_density) == 2
    sparse_first = by_size[0]
    assert 10 <= sparse_first.row < 40 and sparse_first.size > 400
    assert by_density[0].row > 70 and by_density[0].density > 0.8
    assert by_distance[0].row < 40
    assert by_distance_far[0].row > 70
    # Terms are normalised to [0, 1]; the best cluster on each term gets exactly 1.
    for c in by_size:
        assert all(0.0 <= v <= 1.0 for v in c.terms.values())
    assert max(c.terms["size"] for c in by_size) == 1.0
    assert max(c.terms["density"] for c in by_size) == 1.0


def test_score_is_the_documented_weighted_mean():
    g = two_clusters()
    w = ClusterWeights(0.5, 0.4, 0.1)
    for c in localize_goal(g, PAL, "bed", (90, 90), w):
        t = c.terms
        expected = (0.5 * t["density"] + 0.4 * t["size"] + 0.1 * t["distance"]) / 1.0
        assert c.score == pytest.approx(expected)
        assert t["distance"] == pytest.approx(1 - c.distance / np.hypot(96, 96))
    no_ref = localize_goal(g, PAL, "bed", None, w)
    for c in no_ref:
        assert c.distance is None and c.terms["distance"] is None
        assert c.score == pytest.approx((0.5 * c.terms["density"] + 0.4 * c.terms["size"]) / 0.9)


@pytest.mark.parametrize("alias,name", [("sofa", "couch"), ("plant", "potted plant"), ("tv_monitor", "tv"), ("Potted_Plant", "potted plant")])
def test_aliases_find_the_palette_category(alias, name):
    g = free_map(48)
    disk(g, 24, 24, 5, label(name))
    cands = localize_goal(g, PAL, alias)
    assert len(cands) == 1 and g[cands[0].row, cands[0].col] == label(name)


def test_semexp_palette_and_map_tensor_input():
    sem = load_palette("semexp")
    g = free_map(48)
    disk(g, 20, 30, 5, CATEGORY_BASE + sem.category_index("bed"))
    from plmd_cli.labelmap import labels_to_tensor

    from_grid = localize_goal(g, sem, "bed")
    from_tensor = localize_goal(labels_to_tensor(g, sem.n), "semexp", "bed")
    assert [(c.row, c.col, c.size) for c in from_grid] == [(c.row, c.col, c.size) for c in from_tensor]
    assert (from_grid[0].row, from_grid[0].col) == (20, 30)


def test_world_coordinates_come_from_the_grid_spec():
    g = free_map(40)
    disk(g, 10, 30, 4, label("bed"))
    grid = GridSpec(height=40, width=40, metres_per_pixel=0.05, origin_x=-1.0, origin_y=2.0)
    c = localize_goal(g, PAL, "bed", grid=grid)[0]
    assert c.world_xy == pytest.approx(grid.cell_to_world(c.row, c.col))
    assert c.world_xy == pytest.approx((-1.0 + 30.5 * 0.05, 2.0 + 10.5 * 0.05))


def test_subsampling_keeps_the_answer_and_is_deterministic():
    g = free_map(128)
    disk(g, 40, 40, 25, label("bed"))  # ~1960 px
    disk(g, 100, 100, 10, label("bed"))
    full = localize_goal(g, PAL, "bed")
    cfg = LocalizeConfig(max_points=500)
    sub1 = localize_goal(g, PAL, "bed", config=cfg)
    sub2 = localize_goal(g, PAL, "bed", config=cfg)
    assert [c.to_dict() for c in sub1] == [c.to_dict() for c in sub2]
    assert len(sub1) == len(full) == 2
    assert abs(sub1[0].row - 40) <= 2 and abs(sub1[0].col - 40) <= 2
    assert abs(sub1[0].size - full[0].size) / full[0].size < 0.05


def test_bad_inputs_raise_plmd_error():
    with pytest.raises(PlmdError, match="not a category"):
        localize_goal(free_map(8), PAL, "unicorn")
    with pytest.raises(PlmdError):
        ClusterWeights.parse("0.5,0.4")
    with pytest.raises(PlmdError):
        ClusterWeights.parse("a,b,c")
    with pytest.raises(PlmdError):
        ClusterWeights(-1, 0.5, 0.5)
    with pytest.raises(PlmdError):
        localize_goal(np.zeros((2, 2, 2, 2)), PAL, "bed")
