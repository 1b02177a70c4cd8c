"""Guide fusion: how the semantic network takes in the obstacle chain state c_{tau-1}.

All three modulate an encoder feature map f (B, C, h, w) with the guide image g (B, Cg, H, W),
resized to f's resolution, and are residual with a zero-initialised last layer, so a fresh block is
the identity and training starts from the plain UNet.

- `spade` (PLMD, paper eq. 5 / A.1): normalise f per pixel across channels, then spatial
  gamma(g) and beta(g) from small convs on g: f + gamma * norm(f) + beta.
- `cnn`: two 3x3 convs over cat[f, g] with a residual connection.
- `attention`: queries from f, keys/values from g through 1x1 convs; keys/values are pooled to at
  most 16x16 positions so the cost stays linear in the image size.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from plmd_cli.diffusion.config import FUSIONS


def _resize_guide(g: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    if g.shape[-2:] == size:
        return g
    return F.adaptive_avg_pool2d(g, size)


def _zero(module: nn.Module) -> nn.Module:
    for p in module.parameters():
        nn.init.zeros_(p)
    return module


class SpadeFusion(nn.Module):
    def __init__(self, channels: int, guide_channels: int, hidden: int = 16):
        super().__init__()
        self.shared = nn.Sequential(nn.Conv2d(guide_channels, hidden, 3, padding=1), nn.ReLU())
        self.gamma_beta = _zero(nn.Conv2d(hidden, 2 * channels, 3, padding=1))

    def forward(self, f: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        g = _resize_guide(g, f.shape[-2:])
        gamma, beta = self.gamma_beta(self.shared(g)).chunk(2, dim=1)
        # Per-pixel statistics across channels (paper A.1), not batch or instance statistics.
        # (torch.var over dim 1 is several times slower on CPU than this two-pass form.)
        centred = f - f.mean(dim=1, keepdim=True)
        normed = centred * torch.rsqrt((centred * centred).mean(dim=1, keepdim=True) + 1e-5)
        return f + gamma * normed + beta


class CnnFusion(nn.Module):
    def __init__(self, channels: int, guide_channels: int, hidden: int = 16):
        super().__init__()
        self.conv1 = nn.Conv2d(channels + guide_channels, channels, 3, padding=1)
        self.conv2 = _zero(nn.Conv2d(channels, channels, 3, padding=1))

    def forward(self, f: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        g = _resize_guide(g, f.shape[-2:])
        return f + self.conv2(F.silu(self.conv1(torch.cat([f, g], dim=1))))


class AttentionFusion(nn.Module):
    def __init__(self, channels: int, guide_channels: int, hidden: int = 16, max_tokens_side: int = 16):
        super().__init__()
        self.hidden = hidden
        self.max_side = max_tokens_side
        self.q = nn.Conv2d(channels, hidden, 1)
        self.k = nn.Conv2d(guide_channels, hidden, 1)
        self.v = nn.Conv2d(guide_channels, hidden, 1)
        self.out = _zero(nn.Conv2d(hidden, channels, 1))

    def forward(self, f: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        b, _, h, w = f.shape
        g = _resize_guide(g, (h, w))
        side = (min(h, self.max_side), min(w, self.max_side))
        kv_in = _resize_guide(g, side)
        q = self.q(f).flatten(2).transpose(1, 2)  # (B, hw, d)
        k = self.k(kv_in).flatten(2).transpose(1, 2)  # (B, n, d)
        v = self.v(kv_in).flatten(2).transpose(1, 2)
        att = F.scaled_dot_product_attention(q, k, v)  # (B, hw, d)
        return f + self.out(att.transpose(1, 2).reshape(b, self.hidden, h, w))


def make_fusion(kind: str, channels: int, guide_channels: int, hidden: int = 16) -> nn.Module:
    if kind == "spade":
        return SpadeFusion(channels, guide_channels, hidden)
    if kind == "cnn":
        return CnnFusion(channels, guide_channels, hidden)
    if kind == "attention":
        return AttentionFusion(channels, guide_channels, hidden)
    raise ValueError(f"unknown fusion {kind!r}; choose one of {', '.join(FUSIONS)}")
