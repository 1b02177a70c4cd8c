"""Square crops, nearest resize and rotation/flip views keep target, input and truth aligned."""

import numpy as np

from plmd_cli.data.crop import View, make_views, square_bounds
from plmd_cli.labelmap import FREE, OBSTACLE, UNKNOWN, resize_nearest


def room_map():
    lab = np.zeros((100, 120), np.int16)
    lab[20:60, 30:90] = FREE
    lab[20, 30:90] = OBSTACLE
    lab[40:45, 50:55] = 3
    return lab


def test_square_bounds_centres_the_valid_box():
    lab = room_map()
    r0, c0, side = square_bounds(lab != UNKNOWN, 0)
    assert side == 60 and c0 == 30 and r0 == 10  # 40 rows centred in a 60 square


def test_identity_view_crops_and_resizes():
    lab = room_map()
    (out,) = make_views([lab], lab != UNKNOWN, View(), 32, margin=0)
    assert out.shape == (32, 32) and out.dtype == np.int16
    # the 40x60 room fills the width and 2/3 of the height
    rows = np.flatnonzero((out != UNKNOWN).any(axis=1))
    assert (out != UNKNOWN).any(axis=0).all()
    assert abs(len(rows) - 32 * 40 / 60) <= 1
    assert (out == 3).any()


def test_views_apply_the_same_transform_to_every_map():
    lab = room_map()
    partial = np.where(np.arange(120)[None, :] < 60, lab, UNKNOWN).astype(np.int16)
    rng = np.random.default_rng(3)
    for _ in range(5):
        view = View.random(rng)
        a, b = make_views([lab, partial], lab != UNKNOWN, view, 48)
        # the partial map is the full map where it is observed, after any rotation
        seen = b != UNKNOWN
        assert seen.sum() > 50
        assert (a[seen] == b[seen]).all()
        assert (a != UNKNOWN).sum() >= seen.sum()


def test_rotation_keeps_every_label_and_labels_only():
    lab = room_map()
    (out,) = make_views([lab], lab != UNKNOWN, View(37.0, True), 128)
    assert set(np.unique(out)) == {UNKNOWN, FREE, OBSTACLE, 3}


def test_resize_nearest_is_exact_for_integer_factors():
    a = np.arange(16, dtype=np.int16).reshape(4, 4)
    assert (resize_nearest(np.kron(a, np.ones((2, 2), np.int16)), 4) == a).all()
