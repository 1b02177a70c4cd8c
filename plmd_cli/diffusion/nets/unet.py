"""Conditional UNet of DDPM with GroupNorm and self-attention removed (PLMD appendix A.1).

Input is cat[x_t - mu, mu] (IR-SDE's conditioning) plus a sinusoidal embedding of t; output is the
predicted standard-normal noise of x_t. With `cond_channels > 0` the input also holds the net's
own previous x0 estimate (self-conditioning; zeros where there is none yet). With
`guide_channels > 0` every encoder level ends in a fusion block (SPADE by default) fed with the
guide image, which makes it PLMD's semantic network.

Residual blocks end in a zero-initialised conv: without normalisation layers this keeps the
untrained network close to the identity path and training stable.
"""

from __future__ import annotations

import math
import torch
import torch.nn.functional as F
from torch import nn

from plmd_cli.diffusion.config import ARCHITECTURES, FUSIONS, NetConfig  # noqa: F401 - ARCHITECTURES re-exported by nets
from plmd_cli.diffusion.nets.fusion import make_fusion


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.sin(args), torch.cos(args)], dim=1)


class ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int, temb: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, padding=1)
        self.temb = nn.Linear(temb, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1)
        nn.init.zeros_(self.conv2.weight)
        nn.init.zeros_(self.conv2.bias)
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(x)) + self.temb(temb)[:, :, None, None]
        return self.skip(x) + self.conv2(F.silu(h))


class UNet(nn.Module):
    def __init__(self, cfg: NetConfig):
        super().__init__()
        if cfg.guide_channels and cfg.fusion not in FUSIONS:
            raise ValueError(f"unknown fusion {cfg.fusion!r}")
        self.cfg = cfg
        ch = [cfg.base * m for m in cfg.mults]
        temb = cfg.base * 4
        self.temb_mlp = nn.Sequential(nn.Linear(cfg.base, temb), nn.SiLU(), nn.Linear(temb, temb))
        self.inp = nn.Conv2d(2 * cfg.in_channels + cfg.cond_channels, ch[0], 3, padding=1)

        self.down_blocks = nn.ModuleList()
        self.fusions = nn.ModuleList()
        self.downsamples = nn.ModuleList()
        skips = []
        cur = ch[0]
        for i, c in enumerate(ch):
            level = nn.ModuleList()
            for _ in range(cfg.blocks):
                level.append(ResBlock(cur, c, temb))
                cur = c
            self.down_blocks.append(level)
            skips.append(cur)
            self.fusions.append(
                make_fusion(cfg.fusion, cur, cfg.guide_channels, cfg.fusion_hidden) if cfg.guide_channels else nn.Identity()
            )
            last = i == len(ch) - 1
            self.downsamples.append(nn.Identity() if last else nn.Conv2d(cur, cur, 3, stride=2, padding=1))

        self.mid = nn.ModuleList([ResBlock(cur, cur, temb) for _ in range(cfg.mid_blocks)])

        self.up_blocks = nn.ModuleList()
        self.upsamples = nn.ModuleList()
        for i in reversed(range(len(ch))):
            c = ch[i]
            level = nn.ModuleList()
            level.append(ResBlock(cur + skips[i], c, temb))
            cur = c
            for _ in range(cfg.blocks - 1):
                level.append(ResBlock(cur, c, temb))
            self.up_blocks.append(level)
            # The channel-reducing conv runs before the nearest upsampling, at a quarter of the
            # pixels (the full-resolution block that follows smooths the blockiness).
            nxt = ch[i - 1] if i > 0 else c
            self.upsamples.append(nn.Conv2d(cur, nxt, 3, padding=1) if i > 0 else nn.Identity())
            if i > 0:
                cur = nxt
        self.out = nn.Conv2d(cur, cfg.out_channels or cfg.in_channels, 3, padding=1)
        self.levels = len(ch)

    def forward(self, xt: torch.Tensor, mu: torch.Tensor, t, guide: torch.Tensor | None = None,
                self_cond: torch.Tensor | None = None) -> torch.Tensor:
        b, _, h, w = xt.shape
        factor = 2 ** (self.levels - 1)
        if h % factor or w % factor:
            raise ValueError(f"input size {h}x{w} must be divisible by {factor}")
        if not torch.is_tensor(t) or t.ndim == 0:
            t = torch.full((b,), int(t), device=xt.device, dtype=torch.long)
        if self.cfg.guide_channels and guide is None:
            raise ValueError("this network needs a guide image")
        temb = self.temb_mlp(timestep_embedding(t, self.cfg.base))
        parts = [xt - mu, mu]
        if self.cfg.cond_channels:
            parts.append(xt.new_zeros(b, self.cfg.cond_channels, h, w) if self_cond is None else self_cond.to(xt.dtype))
        x = self.inp(torch.cat(parts, dim=1))
        skips = []
        for level, fusion, down in zip(self.down_blocks, self.fusions, self.downsamples):
            for block in level:
                x = block(x, temb)
            if self.cfg.guide_channels:
                x = fusion(x, guide)
            skips.append(x)
            x = down(x)
        for block in self.mid:
            x = block(x, temb)
        for level, up in zip(self.up_blocks, self.upsamples):
            x = torch.cat([x, skips.pop()], dim=1)
            for block in level:
                x = block(x, temb)
            if not isinstance(up, nn.Identity):
                x = F.interpolate(up(x), scale_factor=2, mode="nearest")
        return self.out(F.silu(x))


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
