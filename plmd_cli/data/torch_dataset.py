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
from plmd_cli.core.io import atomic_write_bytes
from plmd_cli.data.store import SUPERVISIONS, open_dataset
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN, Palette, obstacle_rgb, resize_nearest, semantic_rgb

CACHES = ("disk", "memory", "none")


def _npy_bytes(arr: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _to_chw(rgb: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1))).float() / 255.0


class LabelMapPairs(Dataset):
    """Pairs of one split ('train', 'val' or None for all) of one or more dataset folders.

    `root` may name several folders ("a,b" or a list) collected with the same palette, e.g. a
    rendered FBE collection and a larger one: their pairs are concatenated in the order given.

    Decoding three PNGs per pair costs more than a training step of a small net, so the decoded
    grids are cached: with `cache="disk"` (default) in `<dataset>/cache/` as one int8 array per
    (split, supervision, resolution, manifest checksum), built once and memory-mapped by every
    later run; with "memory" only for this process; "none" decodes every time.
    """

    def __init__(
        self,
        root: str | os.PathLike | list,
        split: str | None = "train",
        palette: str | Palette | None = None,
        resolution: int | None = None,
        cache: str = "disk",
        supervision: str = "target",
        on_decode=None,
    ):
        if supervision not in SUPERVISIONS:
            raise PlmdError(f"supervision must be one of {', '.join(SUPERVISIONS)}, got {supervision!r}.")
        if cache not in CACHES:
            raise PlmdError(f"cache must be one of {', '.join(CACHES)}, got {cache!r}.")
        roots = [r for r in (root.split(",") if isinstance(root, str) else [root] if not isinstance(root, list) else root)]
        self.supervision = supervision
        self.datasets = [open_dataset(r, palette=palette) for r in roots]
        first = self.datasets[0]
        for ds in self.datasets[1:]:
            if ds.palette.sha256 != first.palette.sha256:
                raise PlmdError(f"{ds.root} uses palette '{ds.palette.name}' but {first.root} uses '{first.palette.name}'; "
                                "train on datasets of one palette.")
        self.root, self.palette = first.root, first.palette
        self.resolution = int(resolution or first.resolution)
        self.items = [(ds, rec) for ds in self.datasets for rec in ds.split(split)]
        self.records = [rec for _, rec in self.items]
        if not self.records:
            names = ", ".join(str(ds.root) for ds in self.datasets)
            raise PlmdError(f"{names} has no '{split}' pairs in manifest.jsonl; collect more data or pick another split.")
        self._memory: dict[int, tuple[np.ndarray, np.ndarray]] | None = {} if cache == "memory" else None
        self._array = self._disk_cache(split, on_decode) if cache == "disk" else None

    def __len__(self) -> int:
        return len(self.records)

    def _decode(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        ds, rec = self.items[i]
        inp = ds.read(rec, "input")
        if self.supervision == "truth":
            target = np.where(inp != UNKNOWN, inp, ds.read(rec, "truth")).astype(np.int16)
        else:
            target = ds.read(rec, "target")
        return resize_nearest(target, self.resolution), resize_nearest(inp, self.resolution)

    def _disk_cache(self, split, on_decode) -> np.ndarray:
        """(N, 2, R, R) int8 of (target, input) per pair, one file per dataset folder."""
        parts = []
        for ds in self.datasets:
            key = f"{split}-{self.supervision}-{self.resolution}-{ds.meta['manifest_sha256'][:16]}"
            path = ds.root / "cache" / f"pairs-{key}.npy"
            if not path.exists():
                start = sum(len(p) for p in parts)
                n = len(ds.split(split))
                small = CATEGORY_BASE + self.palette.n <= np.iinfo(np.int8).max
                arr = np.empty((n, 2, self.resolution, self.resolution), np.int8 if small else np.int16)
                for k in range(n):
                    arr[k] = np.stack(self._decode(start + k))
                    if on_decode is not None:
                        on_decode(k + 1, n)
                try:
                    atomic_write_bytes(path, _npy_bytes(arr))
                except OSError:  # a read-only dataset folder: keep the decoded array in memory
                    parts.append(arr)
                    continue
            parts.append(np.load(path, mmap_mode="r"))
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def labels(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(target, input) label grids at the dataset's working resolution."""
        if self._array is not None:
            pair = self._array[i]
            return pair[0].astype(np.int16), pair[1].astype(np.int16)
        if self._memory is not None and i in self._memory:
            return self._memory[i]
        pair = self._decode(i)
        if self._memory is not None:
            self._memory[i] = pair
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
