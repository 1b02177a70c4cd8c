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


def cpu_supports_bf16() -> bool:
    """oneDNN's bf16 kernels need AVX-512 BF16 / AMX (or AVX-512 at reduced speed); ask it."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def autocast_dtype(precision: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype for `precision` ('auto' | 'fp32' | 'bf16') on `device`; None = fp32.

    auto: bf16 on CPUs with native bf16 (measured ~3.7x faster than fp32 for a training step of
    the medium net on this project's AMX CPU, see benchmarks/train_speed.py), bf16 or fp16 on
    CUDA, fp32 elsewhere. Weights, optimiser state and losses stay fp32 either way.
    """
    if precision == "fp32":
        return None
    if device.type == "cuda":
        if torch.cuda.is_bf16_supported():
            return torch.bfloat16
        if precision == "bf16":
            raise PlmdError("--precision bf16: this GPU has no bf16 support; use auto (fp16) or fp32.")
        return torch.float16
    if cpu_supports_bf16():
        return torch.bfloat16
    if precision == "bf16":
        raise PlmdError("--precision bf16: this CPU has no native bf16 support; use auto or fp32.")
    return None


def precision_name(dtype: torch.dtype | None) -> str:
    return {None: "fp32", torch.bfloat16: "bf16", torch.float16: "fp16"}[dtype]
