"""The shipped default checkpoint loads, keeps observed cells and completes held-out maps.

The fixtures are four pairs of runs/data-h60's validation split (houses the model never saw):
the partial map the explorer had built after 75-150 steps and the house's true layout. The
first shipped model left every unknown cell white (it scored exactly as "unknown left unknown");
these checks fail for such a model.
"""

from pathlib import Path

import numpy as np
import pytest
import torch

from plmd_cli.diffusion.complete import Completer
from plmd_cli.diffusion.config import default_checkpoint_dir
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, read_label_map

torch.set_num_threads(1)
CHECKPOINT = default_checkpoint_dir()
FIXTURES = Path(__file__).parent / "fixtures" / "heldout"


def _structure(labels):
    """unknown / free / obstacle, with every category cell counted as obstacle (as the obstacle map does)."""
    return np.where(labels >= CATEGORY_BASE, OBSTACLE, labels)


@pytest.fixture(scope="module")
def completions():
    completer = Completer.load(CHECKPOINT)
    pal = completer.palette
    names = sorted(p.name[: -len("_input.png")] for p in FIXTURES.glob("*_input.png"))
    inputs = [read_label_map(FIXTURES / f"{n}_input.png", pal) for n in names]
    truths = [read_label_map(FIXTURES / f"{n}_truth.png", pal) for n in names]
    preds = completer.complete_many(inputs, steps=25, seed=0)
    return pal, inputs, truths, preds


def test_observed_cells_are_kept(completions):
    _, inputs, _, preds = completions
    for inp, pred in zip(inputs, preds):
        np.testing.assert_array_equal(pred[inp != UNKNOWN], inp[inp != UNKNOWN])


def test_unknown_cells_get_free_space_and_obstacles(completions):
    _, inputs, _, preds = completions
    unknown = np.concatenate([(p[i == UNKNOWN]) for i, p in zip(inputs, preds)])
    assert (unknown == FREE).mean() > 0.2  # measured 0.40
    assert (_structure(unknown) == OBSTACLE).mean() > 0.04  # measured 0.14 (0.16 in the true layouts)


def test_completion_beats_leaving_the_unknown_unknown(completions):
    """Cell accuracy of unknown / free / obstacle on the unknown cells, against the true layout
    (measured 0.48 vs 0.37 when they stay unknown; filling them as free scores 0.47)."""
    _, inputs, truths, preds = completions
    region = [i == UNKNOWN for i in inputs]
    acc = np.mean([(_structure(p)[m] == _structure(t)[m]).mean() for p, t, m in zip(preds, truths, region)])
    acc_unknown = np.mean([(_structure(t)[m] == UNKNOWN).mean() for t, m in zip(truths, region)])
    assert acc > acc_unknown + 0.05, (acc, acc_unknown)
