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
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN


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


def _draw_classes(probs: torch.Tensor, generator) -> torch.Tensor:
    """One class per pixel drawn from (B, K, H, W) probabilities (inverse CDF of a uniform)."""
    if isinstance(generator, (list, tuple)):
        u = torch.stack([torch.rand(probs.shape[2:], generator=g) for g in generator])
    else:
        u = torch.rand((probs.shape[0], *probs.shape[2:]), generator=generator)
    cdf = probs.float().cumsum(1)
    return (cdf < u.to(probs.device)[:, None]).sum(1).clamp(max=probs.shape[1] - 1)


def _step(sde, net, x, mu, t, s, sampler, guide, generator, self_cond=None):
    """One reverse step t -> s; returns (x_s, class probabilities of a categorical net or None,
    the estimate a self-conditioned net gets at the next step or None).

    A categorical net's step goes towards one class per pixel drawn from its softmax, not towards
    the softmax mix: the posterior p(x0 | x_t) of a cell is a few separate colours, and the mix of
    them is a colour the map never has. Stepping to the mean keeps every uncertain cell grey until
    the end (measured: a 600-step categorical obstacle net left 98 % of unknown cells grey, which
    the nearest-colour decode calls unknown); stepping to a draw commits each cell gradually, as
    the x0 weight of the bridge grows towards t = 0, and later steps correct earlier draws.
    """
    args = (x, mu, t) if guide is None else (x, mu, t, guide)
    probs = None
    kw = {} if self_cond is None else {"self_cond": self_cond}
    if getattr(net, "categorical", False):
        _, logits = net(*args, with_logits=True, **kw)
        probs = logits.softmax(1)
        x0 = net.class_colors[_draw_classes(probs, generator)].permute(0, 3, 1, 2)
        tt = torch.full((x.shape[0],), int(t), device=x.device, dtype=torch.long)
        noise_pred = sde.noise_from_state(x, x0.to(x.dtype), mu, tt)
    else:
        noise_pred = net(*args, **kw)
    signal = net.self_cond_signal(x, mu, t, noise_pred, probs) if getattr(net, "self_conditioned", False) else None
    z = _randn(x, generator) if sampler == "sde" and s > 0 else None
    return sde.strided_step(x, noise_pred, t, s, mu, z, clip=(0.0, 1.0)), probs, signal  # images live in [0, 1]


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
    stop_after: int | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Run both chains from x_T = mu + lambda z; returns (main, guide) images clamped to [0, 1].

    `stop_after` k runs only the first k steps of the `steps` grid: the states are then not
    completions, but extras hold those steps' beliefs exactly as a full run would (the same
    draws), at k / `steps` of the cost.

    With categorical networks and an `extras` dict: extras["probs"] (and extras["guide_probs"])
    receive the main (and guide) network's class probabilities at the first step (B, K, H, W),
    the model's marginal belief p(x0 | x_T, mu) about every cell; extras["main_last"] /
    extras["guide_last"] those of the last step, which decode the completion (predict_labels).
    A list under extras["per_step"] receives (main, guide) probabilities of every step.
    """
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}")
    sde = model.sde
    x = mu_main + sde.max_sigma * _randn(mu_main, generator)
    c = None
    if model.has_guide:
        c = mu_guide + sde.max_sigma * _randn(mu_guide, generator)
    grid = timesteps(sde.T, steps)
    if stop_after is not None:
        grid = grid[: stop_after + 1]  # the main net's step k still sees the guide at the grid's time k + 1
    sc_guide = sc_main = None  # self-conditioning: each net's estimate from the step before
    for t, s in zip(grid[:-1], grid[1:]):
        if c is not None:
            c, guide_probs, sc_guide = _step(sde, model.guide_net, c, mu_guide, t, s, sampler, None, generator, sc_guide)
        x, main_probs, sc_main = _step(sde, model.main_net, x, mu_main, t, s, sampler, c, generator, sc_main)
        if extras is not None and main_probs is not None:
            extras.setdefault("probs", main_probs)
            extras["main_last"] = main_probs
            if c is not None:
                extras.setdefault("guide_probs", guide_probs)
                extras["guide_last"] = guide_probs
            if "per_step" in extras:
                extras["per_step"].append((main_probs, guide_probs if c is not None else None))
        if on_step is not None:
            on_step(t)
    return x.clamp(0, 1), (c.clamp(0, 1) if c is not None else None)


@torch.inference_mode()
def sample_guide_chain(model: PlmdModel, mu_guide: torch.Tensor, steps=None, sampler="sde", generator=None):
    """The guide chain alone (validation of the obstacle stage)."""
    sde = model.sde
    c = mu_guide + sde.max_sigma * _randn(mu_guide, generator)
    grid = timesteps(sde.T, steps)
    sc = None
    for t, s in zip(grid[:-1], grid[1:]):
        c, _, sc = _step(sde, model.guide_net, c, mu_guide, t, s, sampler, None, generator, sc)
    return c.clamp(0, 1)


@torch.inference_mode()
def oneshot_probabilities(model: PlmdModel, mu: torch.Tensor) -> torch.Tensor:
    """The oneshot variant: class probabilities (B, K, H, W) from the masked map in one pass."""
    _, logits = model.main_net(mu, mu, model.sde.T, with_logits=True)
    return logits.softmax(1)


@torch.inference_mode()
def first_step_belief(model: PlmdModel, inp: torch.Tensor, steps=None, generator=None) -> torch.Tensor:
    """Label grids (B, H, W) -> the first reverse step's belief over every label (B, L, H, W), as
    predict_labels(..., extras) computes it with the same `steps` and generator, without the rest
    of the chain. Observed cells are not pinned. With `steps` unlike the caller's, the semantic net
    sees the guide at another time: steps=1 hands it a clean obstacle draw it was never trained on."""
    return step_beliefs(model, inp, (0,), steps, generator)[0]


@torch.inference_mode()
def step_beliefs(model: PlmdModel, inp: torch.Tensor, at=(0,), steps=None, generator=None) -> list[torch.Tensor]:
    """Label grids (B, H, W) -> the belief over every label (B, L, H, W) at each step index of
    `at` (0: the first step) of one chain run, as first_step_belief computes step 0. Later steps'
    semantic net sees a guide that has committed to a structure, and a semantic state that has
    begun to commit to its own draw. Runs up to the largest index only. A oneshot model's one
    prediction stands for every step."""
    codec, spec = model.codec, model.cfg.spec
    if spec.oneshot:
        return [oneshot_probabilities(model, codec.main(inp))] * len(at)
    if not model.cfg.categorical:
        raise ValueError("a step's belief needs a categorical head")
    n_steps = len(timesteps(model.sde.T, steps)) - 1
    if min(at) < 0 or max(at) >= n_steps:
        raise ValueError(f"step indices {list(at)} outside the chain's {n_steps} steps")
    extras: dict = {"per_step": []}
    sample_chains(model, codec.main(inp), codec.guide(inp), steps, "sde", generator, extras=extras,
                  stop_after=max(at) + 1)
    return [label_probabilities(model, *extras["per_step"][k]) for k in at]


@torch.inference_mode()
def predict_labels(model: PlmdModel, inp: torch.Tensor, steps=None, sampler="sde", generator=None,
                   extras: dict | None = None) -> torch.Tensor:
    """Label grids (B, H, W) at model resolution -> completed grids; observed cells are kept.

    Oneshot models take each cell's most likely class. Diffusion models run the chains; an image
    head's final states decode to the nearest palette colour, a categorical head's to the most
    likely class of its last step (a softmax mix of colours is not a colour: its nearest palette
    entry is biased towards whichever pastel category lies between the mixed ones).
    `extras` as in sample_chains (oneshot models fill "probs"); categorical models also fill
    extras["label_probs"], the first step's belief over every label (label_probabilities).
    """
    codec, spec = model.codec, model.cfg.spec
    wanted = extras is not None  # label_probs only for a caller that reads them
    extras = {} if extras is None else extras
    if spec.oneshot:
        probs = oneshot_probabilities(model, codec.main(inp))
        extras["probs"] = extras["label_probs"] = probs
        return torch.where(inp != UNKNOWN, inp, codec.candidates[spec.main][1].to(inp.device)[probs.argmax(1)])
    mu_main, mu_guide = codec.main(inp), codec.guide(inp)
    mu_main = mu_main.contiguous(memory_format=torch.channels_last)
    mu_guide = None if mu_guide is None else mu_guide.contiguous(memory_format=torch.channels_last)
    x, c = sample_chains(model, mu_main, mu_guide, steps, sampler, generator, extras=extras)
    if model.cfg.categorical:
        if wanted:
            extras["label_probs"] = label_probabilities(model, extras["probs"], extras.get("guide_probs"))
        main = codec.candidates[spec.main][1].to(inp.device)[extras["main_last"].argmax(1)]
        if spec.guide == "obstacle":
            guide = codec.candidates["obstacle"][1].to(inp.device)[extras["guide_last"].argmax(1)]
            main = torch.where(main >= CATEGORY_BASE, main, guide)
        pred = main
    else:
        pred = codec.decode(x, c)
    return torch.where(inp != UNKNOWN, inp, pred)


def label_probabilities(model: PlmdModel, main_probs: torch.Tensor, guide_probs: torch.Tensor | None) -> torch.Tensor:
    """Class probabilities of the chains (B, K, H, W) -> a belief over every label (B, L, H, W).

    The semantic chain's classes are white and the categories; the obstacle chain's unknown, free
    and obstacle. A category's probability is the semantic net's; a structure label's is the
    semantic net's "white" times the obstacle net's belief in it (without a guide: all of white is
    unknown). The combined chain's classes are the labels already."""
    codec, spec = model.codec, model.cfg.spec
    if spec.main == "combined":
        return main_probs.float()
    main_probs = main_probs.float()
    b, _, h, w = main_probs.shape
    out = main_probs.new_zeros(b, codec.class_of["combined"].numel(), h, w)
    labels = codec.candidates[spec.main][1].to(main_probs.device)
    out[:, labels[1:]] = main_probs[:, 1:]
    white = main_probs[:, :1]
    if guide_probs is None:
        out[:, UNKNOWN] = white[:, 0]
    else:
        out[:, codec.candidates["obstacle"][1].to(main_probs.device)] = white * guide_probs.float()
    return out
