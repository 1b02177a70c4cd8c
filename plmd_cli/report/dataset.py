"""Read a plmd dataset folder (docs/dataset-format.md) for evaluation: validated, lazily decoded."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import read_jsonl, sha256_file
from plmd_cli.labelmap import Palette, load_palette, read_label_map

FORMAT = "plmd-dataset"
FORMAT_VERSION = 1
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

    def metres_per_pixel(self) -> tuple[float, str]:
        """The map scale and where it came from ('dataset.json', 'config' or 'default')."""
        for where, d in (("dataset.json", self.info), ("config", self.info.get("config") or {})):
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


def open_dataset(root: str | Path, verify_manifest: bool = True) -> Dataset:
    root = Path(root)
    info_path = root / "dataset.json"
    if not root.is_dir():
        raise PlmdError(f"dataset folder {root} does not exist; create one with plmd collect.")
    if not info_path.exists():
        raise PlmdError(
            f"{info_path} is missing: {root} is not a finished plmd dataset (plmd collect writes it last)."
        )
    import json

    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"{info_path} is not valid JSON ({e}).") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT:
        raise PlmdError(f"{info_path} is not a plmd dataset description (expected \"format\": \"{FORMAT}\").")
    if info.get("format_version") != FORMAT_VERSION:
        raise PlmdError(
            f"{info_path} has format_version {info.get('format_version')}; this plmd reads version {FORMAT_VERSION}."
        )
    palette = load_palette(info.get("palette", "plmd"))
    if info.get("palette_sha256") and info["palette_sha256"] != palette.sha256:
        raise PlmdError(
            f"{info_path} was written with a different '{palette.name}' palette (sha256 mismatch); "
            "use the palette file the dataset was collected with."
        )
    manifest = root / "manifest.jsonl"
    if not manifest.exists():
        raise PlmdError(f"{manifest} is missing; the dataset folder is incomplete.")
    if verify_manifest and info.get("manifest_sha256") and sha256_file(manifest) != info["manifest_sha256"]:
        raise PlmdError(
            f"{manifest} does not match the checksum in dataset.json (the collection was changed or "
            "is unfinished); finish it with plmd collect."
        )
    records = read_jsonl(manifest)
    return Dataset(root, info, palette, records)
