"""The mapper on the real embedded simulator: a 360-degree turn in a procedural house."""

import numpy as np
import pytest
from scipy import ndimage

from plmd_cli.data.collect import category_map_for
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, load_palette
from plmd_cli.mapping.mapper import SemanticMapper
from plmd_cli.world import Action, EmbeddedSimulator, generate_scene


@pytest.fixture(scope="module")
def scene():
    return generate_scene(1)


def turn_360(scene, seed):
    palette = load_palette("plmd")
    sim = EmbeddedSimulator()
    mapper = SemanticMapper(scene.grid, palette.n, sim.sensor, category_map_for(scene.categories, palette))
    obs = sim.reset(scene, scene.sample_start(np.random.default_rng(seed)))
    mapper.reset(obs.pose)
    mapper.update(obs)
    for _ in range(12):  # 12 x 30 degrees
        obs = sim.step(Action.TURN_LEFT)
        mapper.update(obs)
    return mapper.labels(), scene.topdown_labels(palette)


@pytest.mark.parametrize("seed", [1])
def test_360_turn_matches_the_true_map(scene, seed):
    """Tolerance: every obstacle and category cell lies within one cell (5 cm) of a true cell of
    the same kind (>= 99 %); at most 4 % of free cells fall on true obstacles (doorways, which the
    true map draws closed under their lintels, and sub-cell wall edges)."""
    built, truth = turn_360(scene, seed)
    true_obst = (truth == OBSTACLE) | (truth >= CATEGORY_BASE)
    obst = (built == OBSTACLE) | (built >= CATEGORY_BASE)
    assert obst.sum() > 300
    assert (obst & ndimage.binary_dilation(true_obst)).sum() / obst.sum() >= 0.99
    cats = built >= CATEGORY_BASE
    assert cats.sum() > 50
    same = np.zeros_like(cats)
    for c in np.unique(built[cats]):
        same |= (built == c) & ndimage.binary_dilation(truth == c)
    assert same.sum() / cats.sum() >= 0.99
    free = built == FREE
    assert free.sum() > 1000
    assert (free & ndimage.binary_erosion(true_obst)).sum() / free.sum() <= 0.04
