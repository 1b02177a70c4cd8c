"""Reading and writing label maps: PNG/JPEG visual maps and .npy/.npz map arrays (layouts.py).

Images in any common mode load as RGB uint8: RGBA and LA are composited so that transparent
pixels read as unknown (white), palette (P) images are expanded, and 16-bit images are scaled
to 8 bits. Every failure is a PlmdError that names the file.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_save_png, atomic_write_bytes
from plmd_cli.labelmap.convert import (
    UnmatchedColorsError,
    labels_to_rgb,
    rgb_to_labels,
)
from plmd_cli.labelmap.layouts import load_array, partial_to_labels, read_layout_array
from plmd_cli.labelmap.palette import Palette

TENSOR_SUFFIXES = (".npy", ".npz")
LOSSY_SUFFIXES = (".jpg", ".jpeg")


def read_image_rgb(path: str | os.PathLike) -> np.ndarray:
    """Any image file -> (H, W, 3) uint8."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    if not path.exists():
        raise PlmdError(f"{path} does not exist; check the path.")
    if path.is_dir():
        raise PlmdError(f"{path} is a folder, not an image file.")
    try:
        with Image.open(path) as im:
            im.load()
            return _to_rgb(im)
    except UnidentifiedImageError:
        raise PlmdError(f"{path} is not an image PIL can read; give a PNG or JPEG label map.") from None
    except OSError as e:
        raise PlmdError(f"{path} could not be read as an image ({e}); the file may be truncated.") from None


def _to_rgb(im) -> np.ndarray:
    mode = im.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = np.asarray(im, dtype=np.float64)
        # 16-bit grey: scale 0..65535 to 0..255 (an "I" image may hold 8-bit values already).
        scale = 257.0 if arr.max(initial=0) > 255 else 1.0
        grey = np.clip(np.rint(arr / scale), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    if mode == "P":
        im = im.convert("RGBA")
        mode = "RGBA"
    if mode in ("RGBA", "LA", "PA"):
        rgba = np.asarray(im.convert("RGBA"))
        rgb = rgba[..., :3].copy()
        rgb[rgba[..., 3] < 128] = 255  # transparent = unobserved
        return rgb
    return np.asarray(im.convert("RGB")).copy()


def read_label_map(
    path: str | os.PathLike, palette: Palette, snap: bool = False, tolerance: float | None = None
) -> np.ndarray:
    """A visual label map image or a map array file -> label grid in `palette`.

    Arrays may be in any partial-map layout (plmd's tensor, a JSON layout with an `explored`
    channel); top-down maps (SemExp / PONI one-hot) need the scene rules of
    plmd_cli.world.topdown_layers.read_map_labels, which reads every kind, images included.
    """
    path = Path(path)
    if path.suffix.lower() in TENSOR_SUFFIXES:
        arr = read_layout_array(path, palette)
        if arr.layout.kind != "partial":
            raise PlmdError(f"{path} is a top-down map (layout '{arr.layout.name}'); read it with "
                            "plmd_cli.world.topdown_layers.read_map_labels, as the plmd commands do.")
        return partial_to_labels(arr.array, arr.layout, palette)
    rgb = read_image_rgb(path)
    lossy = path.suffix.lower() in LOSSY_SUFFIXES
    try:
        return rgb_to_labels(rgb, palette, tolerance=tolerance, snap=snap, repair_radius=1 if lossy else 0)
    except UnmatchedColorsError as e:
        raise PlmdError(f"{path}: {e}") from None


def write_label_map(path: str | os.PathLike, labels: np.ndarray, palette: Palette) -> Path:
    """Label grid -> PNG visual label map (atomic)."""
    return atomic_save_png(path, labels_to_rgb(labels, palette))


def read_map_tensor(path: str | os.PathLike, palette: Palette | None = None) -> np.ndarray:
    """(n+4, H, W) map tensor from .npy, or .npz (key 'map', or its only array)."""
    path = Path(path)
    arr, _meta = load_array(path)
    if arr.ndim != 3:
        raise PlmdError(f"{path}: a map tensor must have shape (n+4, H, W), got {arr.shape}.")
    if palette is not None and arr.shape[0] != palette.n + 4:
        raise PlmdError(
            f"{path} has {arr.shape[0]} channels but palette '{palette.name}' needs "
            f"{palette.n + 4} ({palette.n} categories + 4); pass the matching --palette, or --layout "
            "when the file is a top-down map in another layout."
        )
    if not np.issubdtype(arr.dtype, np.number) or not np.isfinite(arr).all():
        raise PlmdError(f"{path}: the map tensor must hold finite numbers.")
    return arr.astype(np.float32, copy=False)


def write_map_tensor(path: str | os.PathLike, tensor: np.ndarray, *, metres_per_pixel: float | None = None,
                     origin: tuple[float, float] | None = None, layout: str | None = None) -> Path:
    """Write a map array atomically as .npy or compressed .npz (key 'map'); an .npz also keeps the
    cell size, origin and layout name when given (a .npy holds the bare array)."""
    path = Path(path)
    buf = io.BytesIO()
    if path.suffix.lower() == ".npz":
        extra = {}
        if metres_per_pixel is not None:
            extra["metres_per_pixel"] = np.float64(metres_per_pixel)
        if origin is not None:
            extra["origin"] = np.asarray(origin, np.float64)
        if layout is not None:
            extra["layout"] = np.asarray(layout)
        data = np.asarray(tensor)
        np.savez_compressed(buf, map=data if data.dtype in (np.uint8, bool) else data.astype(np.float32), **extra)
    elif path.suffix.lower() == ".npy":
        data = np.asarray(tensor)
        np.save(buf, data if data.dtype in (np.uint8, bool) else data.astype(np.float32))
    else:
        raise PlmdError(f"{path}: map tensors are written as .npy or .npz.")
    return atomic_write_bytes(path, buf.getvalue())
