"""Fixtures for the diffusion tests: a tiny synthetic dataset and a tiny checkpoint."""

from __future__ import annotations

import pytest
import torch

from plmd_cli.data.synthetic import SyntheticConfig, write_dataset
from plmd_cli.diffusion.checkpoint import save_checkpoint
from plmd_cli.diffusion.model import ModelConfig, PlmdModel
from plmd_cli.labelmap import load_palette

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """16 px synthetic pairs: 3 train scenes, 1 val scene, 2 pairs each."""
    return write_dataset(tmp_path_factory.mktemp("data") / "ds16", scenes=4, pairs_per_scene=2,
                         cfg=SyntheticConfig(resolution=16), seed=7)


def make_checkpoint(path, variant: str = "plmd", resolution: int = 16, T: int = 10, seed: int = 0, head: str = "image"):
    """An untrained (randomly initialised) tiny checkpoint: enough for shape/IO/anchoring tests."""
    torch.manual_seed(seed)
    model = PlmdModel(ModelConfig(variant=variant, arch="tiny", resolution=resolution, T=T, head=head), load_palette("plmd"))
    return save_checkpoint(path, model, {"stages": {}})


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    return make_checkpoint(tmp_path_factory.mktemp("ck") / "plmd-tiny")
