"""Denoising networks: a conditional UNet (no GroupNorm, no self-attention) and guide fusion blocks."""

from plmd_cli.diffusion.nets.fusion import FUSIONS, make_fusion
from plmd_cli.diffusion.nets.unet import ARCHITECTURES, NetConfig, UNet, count_parameters

__all__ = ["ARCHITECTURES", "FUSIONS", "NetConfig", "UNet", "count_parameters", "make_fusion"]
