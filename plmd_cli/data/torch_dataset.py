"""A torch Dataset over a plmd dataset folder (docs/dataset-format.md).

Each item holds the label grids (`target`, `input`, int64 (H, W)) and the visual maps the paper
trains on, as float32 (3, H, W) in [0, 1]: `s_gt`, `c_gt` (semantic and obstacle visual maps of
the target), `s_m`, `c_m` (the same of the input, white = unknown) and `mask` (1, H, W), 1 where
observed. Items are deterministic; augmentation belongs to the training loop, which owns the RNG.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import read_jsonl
from plmd_cli.labelmap import UNKNOWN, Palette, load_palette, obstacle_rgb, read_label_map, semantic_rgb

DATASET_FORMAT = "plmd-dataset"
SUPPORTED_FORMAT_VERSIONS = (1,)


def read_dataset_info(root: str | os.PathLike, palette: str | Palette | None = None) -> dict:
    """Validated dataset.json; `palette` (if given) must be the dataset's palette."""
    root = Path(root)
    info_path = root / "dataset.json"
    if not info_path.is_file():
        raise PlmdError(f"{root} is not a plmd dataset folder (no dataset.json); create one with `plmd collect`.")
    try:
        info = json.loads(info_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"{info_path} is not valid JSON ({e}); the dataset may be incomplete, recollect it.") from None
    if info.get("format") != DATASET_FORMAT or info.get("format_version") not in SUPPORTED_FORMAT_VERSIONS:
        raise PlmdError(
            f"{info_path} has format {info.get('format')!r} version {info.get('format_version')!r}; "
            f"this plmd reads {DATASET_FORMAT} version {SUPPORTED_FORMAT_VERSIONS[-1]}."
        )
    pal = load_palette(info.get("palette", ""))
    if info.get("palette_sha256") and info["palette_sha256"] != pal.sha256:
        raise PlmdError(
            f"{info_path} was written with a different version of palette '{pal.name}' "
            "(sha256 mismatch); use the palette file the dataset was collected with."
        )
    if palette is not None:
        want = load_palette(palette) if not isinstance(palette, Palette) else palette
        if want.sha256 != pal.sha256:
            raise PlmdError(
                f"{root} uses palette '{pal.name}' but '{want.name}' was requested; "
                "train with the dataset's palette or recollect the data."
            )
    return info


def _resize_nearest(labels: np.ndarray, size: int) -> np.ndarray:
    h, w = labels.shape
    if (h, w) == (size, size):
        return labels
    rows = np.minimum(((np.arange(size) + 0.5) * h / size).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(size) + 0.5) * w / size).astype(np.int64), w - 1)
    return labels[rows[:, None], cols[None, :]]


def _to_chw(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float() / 255.0


# What the network learns to produce for the unknown cells: "target" is the paper's s_gt / c_gt,
# the explored map at step F; "truth" is the scene's true layout (collected datasets record it),
# with the observed cells kept as observed, so the model learns to complete towards the real
# house instead of towards what FBE happened to see by step F.
SUPERVISIONS = ("target", "truth")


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
        self.root = Path(root)
        self.info = read_dataset_info(self.root, palette)
        self.palette = load_palette(self.info["palette"])
        self.resolution = int(resolution or self.info["resolution"])
        records = read_jsonl(self.root / "manifest.jsonl")
        self.records = [r for r in records if split is None or r.get("split") == split]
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
        try:
            inp = read_label_map(self.root / rec["input"], self.palette)
            if self.supervision == "truth":
                truth = read_label_map(self.root / rec["truth"], self.palette)
                target = np.where(inp != UNKNOWN, inp, truth).astype(np.int16) if truth.shape == inp.shape else truth
            else:
                target = read_label_map(self.root / rec["target"], self.palette)
        except KeyError as e:
            raise PlmdError(f"{self.root}/manifest.jsonl: pair {rec.get('id')} lacks the field {e}.") from None
        if target.shape != inp.shape:
            raise PlmdError(f"{self.root}: pair {rec['id']} has input and target of different sizes.")
        pair = (_resize_nearest(target, self.resolution), _resize_nearest(inp, self.resolution))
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
