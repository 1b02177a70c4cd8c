"""Fixtures the navigation tests share: tiny checkpoints trained for a few steps on synthetic pairs."""

import pytest


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """A 16 px model trained for a few steps on synthetic pairs: real weights, quick to run."""
    import torch

    from plmd_cli.data.synthetic import SyntheticConfig, write_dataset
    from plmd_cli.diffusion.train import TrainConfig, train

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("assist")
    data = write_dataset(root / "ds16", scenes=4, pairs_per_scene=2, cfg=SyntheticConfig(resolution=16), seed=3)
    out = root / "ck"
    train(TrainConfig.from_flat(data=str(data), out=str(out), arch="tiny", T=10, steps=3, batch_size=2,
                                ckpt_every=10**6, val_every=10**6, val_steps=2, precision="fp32"))
    return out


@pytest.fixture(scope="session")
def tiny_categorical_checkpoint(tiny_checkpoint):
    """The same data, a categorical head: soft class probabilities, as the shipped model gives."""
    from plmd_cli.diffusion.train import TrainConfig, train

    data = tiny_checkpoint.parent / "ds16"
    out = tiny_checkpoint.parent / "ck-categorical"
    train(TrainConfig.from_flat(data=str(data), out=str(out), arch="tiny", T=10, steps=3, batch_size=2, head="categorical",
                                ckpt_every=10**6, val_every=10**6, val_steps=2, precision="fp32"))
    return out
