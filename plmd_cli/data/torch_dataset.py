"""A torch Dataset over a plmd dataset folder (docs/dataset-format.md).

Each item holds the label grids (`target`, `input`, int64 (H, W)) and the visual maps the paper
trains on, as float32 (3, H, W) in [0, 1]: `s_gt`, `c_gt` (semantic and obstacle visual maps of
the target), `s_m`, `c_m` (the same of the input, white = unknown) and `mask` (1, H, W), 1 where
observed. Items are deterministic; augmentation belongs to the training loop, which owns the RNG.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from torch.utils.data import Dataset

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.store import SUPERVISIONS, open_dataset
from plmd_cli.labelmap import UNKNOWN, Palette, obstacle_rgb, resize_nearest, semantic_rgb


def _to_chw(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float() / 255.0


class LabelMapPairs(Dataset):
    """Pairs of one split ('train', 'val' or None for all) of a dataset folder."""

    def __init__(
        self,
        root: str | os.PathLike,
        split: str | None = "train",
        palette: str | Palette | None = None,
        resolution: int | None = None,
        cache: bool = True,
        supervision: str = "target",
    ):
        if supervision not in SUPERVISIONS:
            raise PlmdError(f"supervision must be one of {', '.join(SUPERVISIONS)}, got {supervision!r}.")
        self.supervision = supervision
        self.dataset = open_dataset(root, palette=palette)
        self.root, self.palette = self.dataset.root, self.dataset.palette
        self.resolution = int(resolution or self.dataset.resolution)
        self.records = self.dataset.split(split)
        if not self.records:
            raise PlmdError(f"{self.root} has no '{split}' pairs in manifest.jsonl; collect more data or pick another split.")
        # Decoded pairs are cached (two int16 grids each) unless that would pass ~2 GB.
        fits = len(self.records) * 4 * self.resolution**2 < 2 * 2**30
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] | None = {} if cache and fits else None

    def __len__(self) -> int:
        return len(self.records)

    def labels(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(target, input) label grids at the dataset's working resolution."""
        if self._cache is not None and i in self._cache:
            return self._cache[i]
        rec = self.records[i]
        inp = self.dataset.read(rec, "input")
        if self.supervision == "truth":
            truth = self.dataset.read(rec, "truth")
            target = np.where(inp != UNKNOWN, inp, truth).astype(np.int16)
        else:
            target = self.dataset.read(rec, "target")
        pair = (resize_nearest(target, self.resolution), resize_nearest(inp, self.resolution))
        if self._cache is not None:
            self._cache[i] = pair
        return pair

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        target, inp = self.labels(i)
        return {
            "target": torch.from_numpy(target.astype(np.int64)),
            "input": torch.from_numpy(inp.astype(np.int64)),
            "s_gt": _to_chw(semantic_rgb(target, self.palette)),
            "c_gt": _to_chw(obstacle_rgb(target, self.palette)),
            "s_m": _to_chw(semantic_rgb(inp, self.palette)),
            "c_m": _to_chw(obstacle_rgb(inp, self.palette)),
            "mask": torch.from_numpy((inp != UNKNOWN)[None].astype(np.float32)),
        }
