"""The reverse chains, written out: obstacle (guide) step, then semantic (main) step, in lockstep.

Every step t -> s (s = t-1 with steps == T, a strided grid with fewer) goes through the x0
implied by the predicted noise: `sde` samples the exact bridge p(x_s | x_t, x0_hat), which at
s = t-1 is the optimal reverse state the networks are trained to reproduce plus its posterior
noise; `ode` takes the deterministic DDIM-style jump. (IR-SDE's Euler-Maruyama step is not
used: it disagrees with the training objective, see diffusion/train.py.) The main network at
time t sees the guide state at the next grid time s (t-1 without striding), which is what it
was trained on.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from plmd_cli.diffusion.config import SAMPLERS
from plmd_cli.diffusion.model import PlmdModel
from plmd_cli.labelmap import UNKNOWN


def timesteps(T: int, steps: int | None) -> list[int]:
    """Descending grid from T to 0 with `steps` jumps (T when None)."""
    steps = T if steps is None else max(1, min(int(steps), T))
    grid = np.unique(np.round(np.linspace(0, T, steps + 1)).astype(int))[::-1]
    return [int(v) for v in grid]


def _randn(like: torch.Tensor, generator) -> torch.Tensor:
    """Standard normal noise shaped like `like`; `generator` may be a list, one per batch item.

    Drawn on the CPU so a seed gives the same chain on every device.
    """
    if isinstance(generator, (list, tuple)):
        parts = [torch.randn(like.shape[1:], generator=g, dtype=torch.float32) for g in generator]
        return torch.stack(parts).to(like.device, like.dtype)
    return torch.randn(like.shape, generator=generator, dtype=torch.float32).to(like.device, like.dtype)


def _step(sde, net, x, mu, t, s, sampler, guide, generator, extras=None):
    args = (x, mu, t) if guide is None else (x, mu, t, guide)
    if extras is not None and "probs" not in extras:
        noise_pred, logits = net(*args, with_logits=True)
        if logits is not None:  # the first step's: p(x0 | x_T, mu), the per-cell marginal
            extras["probs"] = logits.softmax(1)
    else:
        noise_pred = net(*args)
    z = _randn(x, generator) if sampler == "sde" and s > 0 else None
    return sde.strided_step(x, noise_pred, t, s, mu, z, clip=(0.0, 1.0))  # images live in [0, 1]


@torch.inference_mode()
def sample_chains(
    model: PlmdModel,
    mu_main: torch.Tensor,
    mu_guide: torch.Tensor | None,
    steps: int | None = None,
    sampler: str = "sde",
    generator=None,  # a torch.Generator, or a list of them (one per batch item)
    on_step: Callable[[int], None] | None = None,
    extras: dict | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Run both chains from x_T = mu + lambda z; returns (main, guide) images clamped to [0, 1].

    With a categorical main network and an `extras` dict, extras["probs"] receives its class
    probabilities at the first step (B, K, H, W): the model's marginal belief about every cell.
    """
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}")
    sde = model.sde
    x = mu_main + sde.max_sigma * _randn(mu_main, generator)
    c = None
    if model.has_guide:
        c = mu_guide + sde.max_sigma * _randn(mu_guide, generator)
    grid = timesteps(sde.T, steps)
    for t, s in zip(grid[:-1], grid[1:]):
        if c is not None:
            c = _step(sde, model.guide_net, c, mu_guide, t, s, sampler, None, generator)
        x = _step(sde, model.main_net, x, mu_main, t, s, sampler, c, generator, extras)
        if on_step is not None:
            on_step(t)
    return x.clamp(0, 1), (c.clamp(0, 1) if c is not None else None)


@torch.inference_mode()
def sample_guide_chain(model: PlmdModel, mu_guide: torch.Tensor, steps=None, sampler="sde", generator=None):
    """The guide chain alone (validation of the obstacle stage)."""
    sde = model.sde
    c = mu_guide + sde.max_sigma * _randn(mu_guide, generator)
    grid = timesteps(sde.T, steps)
    for t, s in zip(grid[:-1], grid[1:]):
        c = _step(sde, model.guide_net, c, mu_guide, t, s, sampler, None, generator)
    return c.clamp(0, 1)


@torch.inference_mode()
def oneshot_probabilities(model: PlmdModel, mu: torch.Tensor) -> torch.Tensor:
    """The oneshot variant: class probabilities (B, K, H, W) from the masked map in one pass."""
    _, logits = model.main_net(mu, mu, model.sde.T, with_logits=True)
    return logits.softmax(1)


@torch.inference_mode()
def predict_labels(model: PlmdModel, inp: torch.Tensor, steps=None, sampler="sde", generator=None,
                   extras: dict | None = None) -> torch.Tensor:
    """Label grids (B, H, W) at model resolution -> completed grids; observed cells are kept.

    Oneshot models take each cell's most likely class; diffusion models run the chains and decode.
    `extras` as in sample_chains (oneshot models always fill it).
    """
    codec = model.codec
    if model.cfg.spec.oneshot:
        probs = oneshot_probabilities(model, codec.main(inp))
        if extras is not None:
            extras["probs"] = probs
        pred = codec.candidates[model.cfg.spec.main][1].to(inp.device)[probs.argmax(1)]
    else:
        mu_main, mu_guide = codec.main(inp), codec.guide(inp)
        mu_main = mu_main.contiguous(memory_format=torch.channels_last)
        mu_guide = None if mu_guide is None else mu_guide.contiguous(memory_format=torch.channels_last)
        x, c = sample_chains(model, mu_main, mu_guide, steps, sampler, generator, extras=extras)
        pred = codec.decode(x, c)
    return torch.where(inp != UNKNOWN, inp, pred)
