import math

import numpy as np
import pytest

from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, load_palette
from plmd_cli.world.sources import generate_scene

from .worlds import box_room_scene


@pytest.fixture(scope="module")
def house_scene():
    return generate_scene(2, max_area=90)


def test_scene_api_shapes(house_scene):
    s = house_scene
    pal = load_palette("plmd")
    assert s.categories == list(pal.categories)
    assert s.grid.metres_per_pixel == 0.05 and s.navigable.shape == s.grid.shape and s.navigable.dtype == bool
    assert [i.id for i in s.instances] == list(range(1, len(s.instances) + 1))
    labels = s.topdown_labels(pal)
    assert labels.dtype == np.int16 and labels.shape == s.grid.shape
    assert labels[0, 0] == UNKNOWN  # the margin outside the house
    assert (labels[s.navigable] == FREE).mean() > 0.97  # navigable floor shows as free
    for ins in s.instances:
        if ins.category in ("bed", "toilet", "couch"):
            r, c = s.grid.world_to_cell(*ins.center_xy)
            assert labels[r, c] == CATEGORY_BASE + pal.category_index(ins.category)
    assert (labels == OBSTACLE).sum() > 100


def test_sample_start_and_geodesic(house_scene):
    s = house_scene
    rng = np.random.default_rng(0)
    a, b = s.sample_start(rng), s.sample_start(rng)
    assert s.is_navigable(a.x, a.y) and s.is_navigable(b.x, b.y)
    d = s.geodesic_distance((a.x, a.y), (b.x, b.y))
    euclid = math.hypot(a.x - b.x, a.y - b.y)
    ref = _grid_dijkstra(s, (a.x, a.y), (b.x, b.y))  # 8-connected paths: FMM is a little shorter
    assert euclid - 0.1 <= d and 0.9 * ref <= d <= ref + 0.05
    assert s.geodesic_distance((a.x, a.y), (a.x, a.y)) < 0.06
    assert s.geodesic_distance((a.x, a.y), (-50.0, -50.0)) == math.inf


def _grid_dijkstra(s, a, b) -> float:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nav = s.navigable
    H, W = nav.shape
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        src = nav[max(0, -dr) : H - max(0, dr), max(0, -dc) : W - max(0, dc)]
        dst = nav[max(0, dr) :, max(0, dc) : W + min(0, dc) if dc < 0 else None][: src.shape[0], : src.shape[1]]
        i0 = idx[max(0, -dr) : H - max(0, dr), max(0, -dc) : W - max(0, dc)]
        i1 = idx[max(0, dr) :, max(0, dc) :][: src.shape[0], : src.shape[1]] if dc >= 0 else idx[dr:, : W + dc][: src.shape[0], : src.shape[1]]
        m = src & dst
        rows.append(i0[m]); cols.append(i1[m]); w.append(np.full(m.sum(), math.hypot(dr, dc) * s.grid.metres_per_pixel))
    g = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(H * W, H * W)).tocsr()
    ra, ca = s.grid.world_to_cell(*a)
    rb, cb = s.grid.world_to_cell(*b)
    return float(dijkstra(g, directed=False, indices=idx[ra, ca])[idx[rb, cb]])


def test_geodesic_in_empty_room_matches_straight_line():
    s = box_room_scene()
    d = s.geodesic_distance((1.0, 1.0), (3.0, 3.0))
    assert d == pytest.approx(math.hypot(2, 2), abs=0.1)


def test_geodesic_goes_around_an_obstacle():
    s = box_room_scene(chair_at=(2.0, 2.0))
    d = s.geodesic_distance((1.2, 2.0), (2.8, 2.0))
    assert d > 1.6 + 0.05  # the straight line crosses the chair
