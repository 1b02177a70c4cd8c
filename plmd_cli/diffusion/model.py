"""The model bundle: variant, the two denoisers, the SDE, and label grid <-> image conversions.

A variant names what the main chain diffuses and what (if anything) guides it:

| variant        | main chain            | guide chain (own SDE + net)        | paper            |
|----------------|-----------------------|------------------------------------|------------------|
| `plmd`         | semantic visual map   | obstacle visual map, fused by SPADE | PLMD             |
| `ir-sde`       | combined label map    | none                               | w/o G_phi, IR-SDE|
| `no-obstacle`  | semantic visual map   | none                               | w/o obstacle map |
| `strdiffusion` | combined label map    | grayscale of the combined map      | StrDiffusion     |
| `oneshot`      | combined label map, predicted in one step from the masked map (no chain) | - | a learned baseline |

Images are float in [0, 1]; white is unknown. Decoding snaps each pixel to the nearest colour the
representation can draw, so it never produces a colour outside the palette.
"""

from __future__ import annotations

import torch
from torch import nn

from plmd_cli.diffusion.config import VARIANTS, ModelConfig, VariantSpec  # noqa: F401 - re-exported
from plmd_cli.diffusion.nets import UNet
from plmd_cli.diffusion.sde import MeanRevertingSDE
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, Palette


# ---- label grids <-> images -------------------------------------------------------------------


class Codec:
    """Label grid (B, H, W) long <-> the variant's images (B, C, H, W) in [0, 1]."""

    def __init__(self, palette: Palette, spec: VariantSpec):
        self.palette, self.spec = palette, spec
        colors = torch.from_numpy(palette.label_colors()).float() / 255.0  # (K, 3), row = label
        white = torch.ones(3)
        sem = colors.clone()
        sem[:CATEGORY_BASE] = white
        obs = colors.clone()
        obs[CATEGORY_BASE:] = colors[OBSTACLE]
        gray = (colors @ torch.tensor([0.299, 0.587, 0.114]))[:, None]
        self.luts = {"combined": colors, "semantic": sem, "obstacle": obs, "gray": gray}
        k = colors.shape[0]
        # The classes each image kind can draw: (colour of each class, label it decodes to). They are
        # the decoding candidates and the outputs of a categorical head.
        cats = torch.arange(CATEGORY_BASE, k)
        self.candidates = {
            "combined": (colors, torch.arange(k)),
            "semantic": (torch.cat([white[None], colors[CATEGORY_BASE:]]), torch.cat([torch.tensor([UNKNOWN]), cats])),
            "obstacle": (torch.stack([white, colors[FREE], colors[OBSTACLE]]), torch.tensor([UNKNOWN, FREE, OBSTACLE])),
            "gray": (gray, torch.arange(k)),
        }
        # label -> class index of each kind (a category is an obstacle to the obstacle chain, and
        # anything but a category is white to the semantic chain).
        ident = torch.arange(k)
        self.class_of = {
            "combined": ident, "gray": ident,
            "semantic": torch.where(ident >= CATEGORY_BASE, ident - CATEGORY_BASE + 1, 0),
            "obstacle": torch.where(ident == UNKNOWN, 0, torch.where(ident == FREE, 1, 2)),
        }

    def image(self, labels: torch.Tensor, kind: str) -> torch.Tensor:
        lut = self.luts[kind].to(labels.device)
        return lut[labels.long()].permute(0, 3, 1, 2).contiguous()

    def classes(self, labels: torch.Tensor, kind: str) -> torch.Tensor:
        """Label grid (B, H, W) -> class index of each cell for a categorical head of `kind`."""
        return self.class_of[kind].to(labels.device)[labels.long()]

    def main(self, labels: torch.Tensor) -> torch.Tensor:
        return self.image(labels, self.spec.main)

    def guide(self, labels: torch.Tensor) -> torch.Tensor | None:
        return None if self.spec.guide is None else self.image(labels, self.spec.guide)

    def nearest(self, img: torch.Tensor, kind: str) -> torch.Tensor:
        colors, labels = (t.to(img.device) for t in self.candidates[kind])
        d = ((img[:, None] - colors[None, :, :, None, None]) ** 2).sum(2)  # (B, K, H, W)
        return labels[d.argmin(1)]

    def decode(self, main_img: torch.Tensor, guide_img: torch.Tensor | None) -> torch.Tensor:
        """Images -> label grid (B, H, W) long; cells a variant cannot say anything about stay unknown."""
        main = self.nearest(main_img.float(), self.spec.main)
        if self.spec.main == "combined":
            return main
        if self.spec.guide == "obstacle":
            return torch.where(main >= CATEGORY_BASE, main, self.nearest(guide_img.float(), "obstacle"))
        return main  # semantic only (no-obstacle): categories, unknown elsewhere


# ---- the denoiser -----------------------------------------------------------------------------


class Denoiser(nn.Module):
    """A UNet wrapped so that it always returns the noise estimate the SDE needs.

    With prediction="x0" the UNet outputs a correction F and the denoiser returns the noise that
    x0_hat = mu + F implies: noise = (x_t - mu - (x0_hat - mu) e^{-theta_bar_t}) / sigma_bar_t.
    This is noise prediction with a fixed, t-dependent skip connection (a preconditioning, as in
    EDM): the raw noise target asks a norm-free UNet for input gains up to 1/sigma_bar_1 (about
    770 for the default schedule), which it learns slowly; the x0 form starts from the best
    zero-knowledge guess (the masked map) and has a bounded target at every t. The training loss,
    sampling and the score are unchanged.

    With a categorical head (`class_colors` given, (K, C)) the UNet outputs K logits per pixel and
    x0_hat = softmax(logits) @ class_colors, a convex mix of the colours the chain can draw. The
    SDE sees the same kind of x0 estimate, but the net can be taught with cross-entropy, which
    gives rare classes (a bed among free cells) a gradient that a colour-space L2 barely does,
    and its softmax is a per-cell class probability that goal finding can use directly.

    The logits are the UNet's plus the exact per-pixel log-likelihood log p(x_t | x0 = class k)
    (sde.class_log_likelihood): Bayes' rule with the net as the prior from context. Reading a
    cell's own class off a nearly noise-free x_t is then free at small t instead of something
    the net must learn (a 600-step probe without it read only 84 % of cells right at t = 1), and
    the net spends its capacity where x_t says nothing: the layout of unseen rooms.
    """

    def __init__(self, unet: UNet, sde: MeanRevertingSDE, prediction: str = "x0",
                 class_colors: torch.Tensor | None = None, likelihood: bool = True):
        super().__init__()
        self.unet = unet
        self.sde = sde
        self.prediction = prediction
        self.categorical = class_colors is not None
        self.likelihood = likelihood  # off for the oneshot baseline, whose x_t is the masked map itself
        if self.categorical:  # derived from the palette: not part of the saved weights
            self.register_buffer("class_colors", class_colors.float(), persistent=False)

    @property
    def self_conditioned(self) -> bool:
        return self.unet.cfg.cond_channels > 0

    def forward(self, xt: torch.Tensor, mu: torch.Tensor, t, guide: torch.Tensor | None = None,
                with_logits: bool = False, self_cond: torch.Tensor | None = None):
        """The noise estimate of x_t; with `with_logits` also the class logits (None without a
        categorical head). Logits come out in float32 whatever the autocast precision.
        `self_cond` is this net's previous estimate (self_cond_signal), None = none yet."""
        out = self.unet(xt, mu, t, guide, self_cond).float()
        t = _per_item(t, xt)
        logits = None
        if self.categorical:
            logits = out + self.sde.class_log_likelihood(xt, mu, self.class_colors, t) if self.likelihood else out
            out = torch.einsum("bkhw,kc->bchw", logits.softmax(1), self.class_colors) - mu.float()
        if self.prediction == "noise":
            noise = out
        else:
            noise = self.sde.noise_from_state(xt.float(), mu.float() + out, mu.float(), t)
        return (noise, logits) if with_logits else noise

    def self_cond_signal(self, xt: torch.Tensor, mu: torch.Tensor, t, noise: torch.Tensor,
                         probs: torch.Tensor | None) -> torch.Tensor:
        """What the next call gets as `self_cond`: a categorical head's class probabilities (a mix
        of colours would hide which classes are in play), else the x0 image the noise implies."""
        if probs is not None:
            return probs
        return self.sde.x0_from_noise(xt.float(), noise, mu.float(), _per_item(t, xt)).clamp(0, 1)  # images live in [0, 1]


def _per_item(t, xt: torch.Tensor) -> torch.Tensor:
    """A timestep as one long per batch item (callers may pass a plain int)."""
    if not torch.is_tensor(t) or t.ndim == 0:
        return torch.full((xt.shape[0],), int(t), device=xt.device, dtype=torch.long)
    return t


# ---- the bundle --------------------------------------------------------------------------------


class PlmdModel(nn.Module):
    """Guide denoiser (or None), main denoiser, and the SDE both run on (one schedule each, shared)."""

    def __init__(self, cfg: ModelConfig, palette: Palette):
        super().__init__()
        self.cfg = cfg.validate()
        self.palette = palette
        self.codec = Codec(palette, cfg.spec)
        self.sde = MeanRevertingSDE(T=cfg.T, max_sigma=cfg.max_sigma, schedule=cfg.schedule, eps=cfg.eps)
        n, spec = palette.n, cfg.spec

        def denoiser(net_cfg, kind):
            colors = self.codec.candidates[kind][0] if cfg.categorical else None
            return Denoiser(UNet(net_cfg), self.sde, cfg.prediction, colors, likelihood=not spec.oneshot)

        self.guide_net = denoiser(cfg.guide_net_config(n), spec.guide) if spec.guide else None
        self.main_net = denoiser(cfg.main_net_config(n), spec.main)

    @property
    def has_guide(self) -> bool:
        return self.guide_net is not None
