"""Turning full-grid label maps into training pairs: rotate/flip, square crop, nearest resize.

One `View` (rotation angle, flip) is applied identically to the target, the input mask and the
scene's true map, so the three stay pixel-aligned. The crop is a square around the target's
observed cells (the paper crops around valid pixels), padded with unknown where it leaves the map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from plmd_cli.labelmap import UNKNOWN, resize_nearest


@dataclass(frozen=True)
class View:
    angle_deg: float = 0.0
    flip: bool = False  # mirror left-right after rotating

    @classmethod
    def random(cls, rng: np.random.Generator) -> "View":
        return cls(angle_deg=float(rng.uniform(0.0, 360.0)), flip=bool(rng.random() < 0.5))

    @property
    def identity(self) -> bool:
        return self.angle_deg == 0.0 and not self.flip


def pad_crop(labels: np.ndarray, r0: int, c0: int, size: int) -> np.ndarray:
    """labels[r0:r0+size, c0:c0+size] with UNKNOWN outside the map."""
    out = np.full((size, size), UNKNOWN, dtype=np.int16)
    h, w = labels.shape
    sr0, sc0 = max(0, r0), max(0, c0)
    sr1, sc1 = min(h, r0 + size), min(w, c0 + size)
    if sr0 < sr1 and sc0 < sc1:
        out[sr0 - r0 : sr1 - r0, sc0 - c0 : sc1 - c0] = labels[sr0:sr1, sc0:sc1]
    return out


def rotate_square(a: np.ndarray, view: View) -> np.ndarray:
    if view.identity:
        return a
    n = a.shape[0]
    m = cv2.getRotationMatrix2D(((n - 1) / 2.0, (n - 1) / 2.0), view.angle_deg, 1.0)
    out = cv2.warpAffine(a.astype(np.int16), m, (n, n), flags=cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=int(UNKNOWN))
    if view.flip:
        out = out[:, ::-1]
    return np.ascontiguousarray(out, dtype=np.int16)


def square_bounds(mask: np.ndarray, margin: int) -> tuple[int, int, int] | None:
    """(r0, c0, side) of the smallest square (plus margin) around the True cells of mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    h = rows[-1] - rows[0] + 1
    w = cols[-1] - cols[0] + 1
    side = int(max(h, w)) + 2 * margin
    r0 = int(rows[0] + (h - 1) / 2.0 - (side - 1) / 2.0)
    c0 = int(cols[0] + (w - 1) / 2.0 - (side - 1) / 2.0)
    return r0, c0, side


def _view_geometry(valid: np.ndarray, view: View, margin: int):
    """Where `make_views` cuts: the rotation square (br0, bc0, big) and the final square (sr0, sc0, s)."""
    b = square_bounds(valid, 0)
    if b is None:
        return None
    r0, c0, side = b
    big = int(math.ceil(side * math.sqrt(2))) + 2 * margin + 2
    br0 = r0 + side // 2 - big // 2
    bc0 = c0 + side // 2 - big // 2
    valid_big = rotate_square(pad_crop(valid.astype(np.int16), br0, bc0, big), view) > 0
    sb = square_bounds(valid_big, margin)
    assert sb is not None
    return br0, bc0, big, *sb


def crop_side_cells(valid: np.ndarray, view: View, margin: int = 2) -> int | None:
    """Side, in source cells, of the square that `make_views` resizes: the pair's map scale is
    side * cell size / resolution metres per pixel."""
    geometry = _view_geometry(valid, view, margin)
    return None if geometry is None else int(geometry[-1])


def make_views(maps: list[np.ndarray | None], valid: np.ndarray, view: View, resolution: int,
               margin: int = 2) -> list[np.ndarray | None] | None:
    """Apply `view` to every map (None passes through), crop around `valid`, resize.

    Rotation happens on a square big enough for any angle (the crop's circumscribed square), so
    no observed cell is cut off by the rotation. Returns None when nothing is valid.
    """
    geometry = _view_geometry(valid, view, margin)
    if geometry is None:
        return None
    br0, bc0, big, sr0, sc0, s = geometry
    out: list[np.ndarray | None] = []
    for m in maps:
        if m is None:
            out.append(None)
            continue
        rot = rotate_square(pad_crop(m, br0, bc0, big), view)
        out.append(resize_nearest(pad_crop(rot, sr0, sc0, s), resolution))
    return out
