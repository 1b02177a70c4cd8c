"""Where the networks run: the torch device, and the arithmetic precision on it."""

from __future__ import annotations

import torch

from plmd_cli.core.errors import PlmdError


def resolve_device(name: str) -> torch.device:
    """'auto' | 'cpu' | 'cuda' | 'cuda:N' -> torch.device; PlmdError if unusable here."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError:
        raise PlmdError(f"device {name!r} is not a torch device; use cpu, cuda, cuda:0 or auto.") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise PlmdError(f"device {name} was asked for but CUDA is not available; use cpu.")
    return dev
