"""What the one-shot head probes (goal_head_probe.py, room_head_probe.py) share: a shipped oneshot
net widened by extra output channels, its fine-tuning loop, and evaluate's probability goal pick.
Imported by those scripts (run as files from experiments/probes/, which puts this folder on sys.path)."""

from __future__ import annotations

import sys
import time
from typing import Callable

import numpy as np
import torch

from plmd_cli.diffusion.checkpoint import load_checkpoint
from plmd_cli.diffusion.train import augment_labels
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN
from plmd_cli.localize import ProbabilityConfig, localize_probability


def load_oneshot(checkpoint: str):
    model, _ = load_checkpoint(checkpoint)
    if not model.cfg.spec.oneshot:
        raise SystemExit(f"{checkpoint} is not a oneshot checkpoint.")
    return model


def widen(model, extra: int, bias: float = 0.0, noise: float = 0.0):
    """Give the oneshot net's output conv `extra` more channels (zero weights plus N(0, noise), bias
    `bias`); returns its forward pass: input labels -> (class logits, extra logits)."""
    unet = model.main_net.unet
    old = unet.out
    k = old.out_channels
    new = torch.nn.Conv2d(old.in_channels, k + extra, 3, padding=1)
    with torch.no_grad():
        new.weight.zero_()
        new.bias.fill_(bias)
        new.weight[:k], new.bias[:k] = old.weight, old.bias
        if noise:
            new.weight[k:].normal_(0, noise)
    unet.out = new

    def forward(inp: torch.Tensor):
        mu = model.codec.image(inp, "combined")
        out = unet(mu, mu, torch.full((inp.shape[0],), model.sde.T, dtype=torch.long)).float()
        return out[:, :k], out[:, k:]

    return forward


def fine_tune(unet, steps: int, lr: float, step_loss: Callable[[torch.Generator], torch.Tensor]) -> None:
    """`steps` AdamW steps at a constant `lr` (no EMA), gradients clipped at 1; `step_loss(g)` draws
    its batch from `g` (seeded once, so the batches are the same in every arm) and returns the loss."""
    opt = torch.optim.AdamW(unet.parameters(), lr=lr, weight_decay=0.0)
    g = torch.Generator().manual_seed(1)
    t0 = time.time()
    unet.train()
    for step in range(1, steps + 1):
        loss = step_loss(g)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(unet.parameters(), 1.0)
        opt.step()
        if step % 100 == 0:
            print(f"step {step}/{steps} loss {loss.item():.3f} {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    unet.eval()


def draw_batch(pairs, g: torch.Generator, layers: np.ndarray | None = None, size: int = 8):
    """(pair indices, (B, 2 [+1], H, W) long): `size` random (target, input) pairs [plus a per-pair
    layer such as its rooms], rotated and flipped together."""
    idx = torch.randint(len(pairs), (size,), generator=g)
    rot, flip = torch.randint(4, (size,), generator=g), torch.randint(2, (size,), generator=g)
    stack = [np.stack(pairs.labels(int(i)) + (() if layers is None else (layers[int(i)],))) for i in idx]
    return idx, augment_labels(torch.from_numpy(np.stack(stack).astype(np.int64)), rot, flip)


def category_probs(logits: torch.Tensor, inp: np.ndarray, n: int) -> np.ndarray:
    """(n, H, W) category probabilities of one map's class logits (1, K, H, W); observed cells hold
    their observed category, as Completer pastes them."""
    cat = logits.softmax(1)[0, CATEGORY_BASE : CATEGORY_BASE + n].numpy().copy()
    return keep_observed(cat, inp)


def keep_observed(probs: np.ndarray, inp: np.ndarray) -> np.ndarray:
    """`probs` (n, H, W) with each observed cell set to its observed category (1) or nothing (0)."""
    seen = inp != UNKNOWN
    for c in range(len(probs)):
        probs[c][seen] = inp[seen] == CATEGORY_BASE + c
    return probs


def best_cell(probs: np.ndarray, palette, goal: str, metres_per_pixel: float) -> tuple[int, int]:
    """Evaluate's probability goal pick: the centre of the 1 m disc with the most goal probability."""
    best = localize_probability(probs, palette, goal, metres_per_pixel=metres_per_pixel,
                                prob=ProbabilityConfig(floor=0.0)).best
    return best.row, best.col
