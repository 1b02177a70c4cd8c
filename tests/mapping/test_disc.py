"""stamp_disc: the one disc every map layer stamps (agent footprint, chosen and retired goals); dilate."""

import numpy as np
from scipy import ndimage

from plmd_cli.mapping.disc import dilate, disk, stamp_disc


def test_stamp_matches_disk_inside_and_clips_at_the_border():
    g = np.zeros((20, 20), bool)
    stamp_disc(g, (10, 10), 3)
    assert (g[7:14, 7:14] == disk(3)).all() and g.sum() == disk(3).sum() == 29
    edge = np.zeros((20, 20), bool)
    stamp_disc(edge, (0, 19), 3)
    assert (edge[:4, 16:] == disk(3)[3:, :4]).all() and edge.sum() == disk(3)[3:, :4].sum()
    outside = np.zeros((20, 20), bool)
    stamp_disc(outside, (-10, 5), 3)
    stamp_disc(outside, (5, 40), 3)
    assert not outside.any()


def test_stamp_overwrites_or_adds():
    g = np.full((9, 9), 0.5, np.float32)
    stamp_disc(g, (4, 4), 2, 1.0)
    assert set(np.unique(g)) == {0.5, 1.0} and (g == 1.0).sum() == 13
    h = np.zeros((9, 9), np.float32)
    stamp_disc(h, (4, 4), 2, 1.0, add=True)
    stamp_disc(h, (4, 5), 2, 1.0, add=True)
    assert h[4, 4] == 2.0 and h[4, 2] == 1.0 and h[4, 7] == 1.0 and h[0, 0] == 0.0


def test_dilate_matches_scipy_binary_dilation_up_to_the_border():
    rng = np.random.default_rng(3)
    for radius in (1, 4, 6):
        mask = rng.random((97, 61)) < 0.02
        mask[0, :] = mask[:, -1] = True  # cells on the border spread inwards only
        assert np.array_equal(dilate(mask, disk(radius)), ndimage.binary_dilation(mask, structure=disk(radius)))
