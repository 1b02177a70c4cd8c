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
    done = completer.complete_all(inputs, steps=25, seed=0)
    return pal, inputs, truths, [d.labels for d in done], [d.mode for d in done]


def test_observed_cells_are_kept(completions):
    _, inputs, _, preds, modes = completions
    for inp, pred, mode in zip(inputs, preds, modes):
        np.testing.assert_array_equal(pred[inp != UNKNOWN], inp[inp != UNKNOWN])
        np.testing.assert_array_equal(mode[inp != UNKNOWN], inp[inp != UNKNOWN])


def test_unknown_cells_get_free_space_and_obstacles(completions):
    _, inputs, _, preds, _ = completions
    unknown = np.concatenate([(p[i == UNKNOWN]) for i, p in zip(inputs, preds)])
    assert (unknown == FREE).mean() > 0.2  # measured 0.56 (0.40 before the obstacle fine-tune, 0.48 before the anneal)
    assert (_structure(unknown) == OBSTACLE).mean() > 0.04  # measured 0.16 (0.16 in the true layouts)
    assert (unknown >= CATEGORY_BASE).mean() > 0.01  # measured 0.05: it draws objects, not only walls


def _structure_accuracy(preds, truths, regions):
    return np.mean([(_structure(p)[m] == _structure(t)[m]).mean() for p, t, m in zip(preds, truths, regions)])


def test_completion_beats_leaving_the_unknown_unknown_and_filling_it_as_free(completions):
    """Cell accuracy of unknown / free / obstacle on every unknown cell, against the true layout
    (outside the house is unknown there). Measured: one sample 0.64, the posterior mode 0.70 (0.50 / 0.61 before the
    obstacle fine-tune of 2026-12-22, 0.56 / 0.63 after its first 3,500 steps, 0.59 / 0.68 after
    9,000, before the anneal);
    leaving the cells unknown 0.37, filling them as free 0.47."""
    _, inputs, truths, preds, modes = completions
    regions = [i == UNKNOWN for i in inputs]
    sample, mode = _structure_accuracy(preds, truths, regions), _structure_accuracy(modes, truths, regions)
    as_unknown = np.mean([(_structure(t)[m] == UNKNOWN).mean() for t, m in zip(truths, regions)])
    as_free = np.mean([(_structure(t)[m] == FREE).mean() for t, m in zip(truths, regions)])
    assert sample > as_unknown + 0.05, (sample, as_unknown)
    assert mode > as_free + 0.05, (mode, as_free)
