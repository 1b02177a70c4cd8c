"""A plmd dataset folder (docs/dataset-format.md) as evaluation reads it.

Validation is plmd_cli.data.store's; this adds lazy per-file decoding with clear errors, the
truth-or-target choice and the map scale (metres per pixel) that the 1 m goal hit needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import Palette, read_label_map

# Metres per pixel when dataset.json does not say (the mapper's 5 cm cells, no rescaling).
DEFAULT_METRES_PER_PIXEL = 0.05


@dataclass
class Dataset:
    root: Path
    info: dict
    palette: Palette
    records: list[dict]

    @property
    def resolution(self) -> int:
        return int(self.info.get("resolution", 0))

    def split(self, name: str) -> list[dict]:
        return [r for r in self.records if r.get("split") == name]

    def metres_per_pixel(self, record: dict | None = None) -> tuple[float, str]:
        """The map scale and where it came from ('pair', 'dataset.json', 'config' or 'default').

        Collected pairs are crops of different sizes resized to one resolution, so the scale is
        per pair when the manifest records it.
        """
        sources = [("pair", record or {}), ("dataset.json", self.info), ("config", self.info.get("config") or {})]
        for where, d in sources:
            for key in ("metres_per_pixel", "meters_per_pixel", "map_resolution_m"):
                value = d.get(key) if isinstance(d, dict) else None
                if isinstance(value, (int, float)) and value > 0:
                    return float(value), where
        return DEFAULT_METRES_PER_PIXEL, "default"

    def read(self, record: dict, key: str) -> np.ndarray:
        path = self.root / record[key]
        if not path.exists():
            raise PlmdError(
                f"{path} is listed in {self.root / 'manifest.jsonl'} but missing; "
                "re-run plmd collect on this folder or restore the file."
            )
        labels = read_label_map(path, self.palette)
        res = self.resolution
        if res and labels.shape != (res, res):
            raise PlmdError(f"{path} is {labels.shape[1]}x{labels.shape[0]}, but dataset.json says {res}x{res}.")
        return labels

    def has(self, record: dict, key: str) -> bool:
        return bool(record.get(key)) and (self.root / record[key]).exists()


def open_dataset(root: str | Path) -> Dataset:
    """Validate and open a dataset folder (format, palette checksum, manifest checksum)."""
    from plmd_cli.data.store import open_dataset as open_store

    root = Path(root)
    if not root.is_dir():
        raise PlmdError(f"dataset folder {root} does not exist; create one with plmd collect.")
    store = open_store(root)
    return Dataset(root, store.meta, store.palette, store.records)
