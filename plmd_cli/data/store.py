"""The dataset folder (docs/dataset-format.md): atomic, resumable writing and validated reading.

Unit of work = one (scene, episode). A unit writes its pair PNGs atomically, then its manifest
shard `episodes/<unit>/pairs.jsonl` atomically; a unit with a shard is complete and is skipped on
resume, a unit without one is redone from scratch (same seed, so the same bytes over any orphan
files it left). `finalize` merges the shards in unit order into `manifest.jsonl` and writes
`dataset.json` last. Hence a killed run, restarted, ends byte-identical to an uninterrupted one,
and no listed file is ever half-written.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plmd_cli.core.config import changed_settings
from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_json, atomic_write_text, read_jsonl, sha256_file
from plmd_cli.labelmap import Palette, load_palette, load_recorded_palette, read_label_map, write_label_map

FORMAT = "plmd-dataset"
FORMAT_VERSION = 1
CONFIG_FILE = "collect_config.json"  # written first: a resumed run must use the same settings

# What the network learns to produce for the unknown cells: "target" is the paper's s_gt / c_gt,
# the explored map at step F; "truth" is the scene's true layout (collected datasets record it),
# with the observed cells kept as observed, so the model learns to complete towards the real
# house instead of towards what FBE happened to see by step F.
SUPERVISIONS = ("target", "truth")


@dataclass(frozen=True)
class PairImages:
    input: np.ndarray
    target: np.ndarray
    truth: np.ndarray | None


class DatasetWriter:
    def __init__(self, root: str | os.PathLike, config: dict, palette: Palette) -> None:
        self.root = Path(root)
        self.config = config
        self.palette = palette

    # ---- lifecycle ----------------------------------------------------------------------
    def open(self) -> bool:
        """Create or resume the folder. Returns True when the dataset is already complete."""
        if self.root.exists() and not self.root.is_dir():
            raise PlmdError(f"--out {self.root} is a file; give a folder for the dataset.")
        cfg_path = self.root / CONFIG_FILE
        if cfg_path.exists():
            try:
                old = json.loads(cfg_path.read_text())
            except (OSError, json.JSONDecodeError):
                raise PlmdError(f"{cfg_path} is unreadable; delete {self.root} or choose another --out.") from None
            changed = changed_settings(old, self.config)
            if changed:
                raise PlmdError(
                    f"{self.root} holds a collection made with other settings ({changed}); "
                    "rerun with the same flags to resume, or choose another --out."
                )
        elif self.root.exists() and any(self.root.iterdir()):
            raise PlmdError(f"--out {self.root} exists and is not a plmd collection; choose an empty or new folder.")
        self.root.mkdir(parents=True, exist_ok=True)
        if not cfg_path.exists():
            atomic_write_json(cfg_path, self.config)
        self._remove_temp_files()
        return (self.root / "dataset.json").exists()

    def _remove_temp_files(self) -> None:
        """Temp files of atomic writes a kill interrupted (`.<name>.<random>.tmp`)."""
        for sub in ("pairs", "episodes", "."):
            d = self.root / sub
            if d.is_dir():
                for p in d.rglob(".*.tmp"):
                    p.unlink(missing_ok=True)

    def shard_path(self, unit: str) -> Path:
        return self.root / "episodes" / unit / "pairs.jsonl"

    def unit_done(self, unit: str) -> bool:
        return self.shard_path(unit).exists()

    # ---- writing one unit -----------------------------------------------------------------
    def write_pair(self, pair_id: str, images: PairImages) -> dict:
        """Write a pair's PNGs; returns the manifest fields for the files (paths + sha256)."""
        rec: dict = {"sha256": {}}
        for kind in ("input", "target", "truth"):
            arr = getattr(images, kind)
            if arr is None:
                continue
            rel = f"pairs/{pair_id}_{kind}.png"
            write_label_map(self.root / rel, arr, self.palette)
            rec[kind] = rel
            rec["sha256"][kind] = sha256_file(self.root / rel)
        return rec

    def write_episode_map(self, unit: str, name: str, labels: np.ndarray) -> str:
        rel = f"episodes/{unit}/{name}.png"
        write_label_map(self.root / rel, labels, self.palette)
        return rel

    def finish_unit(self, unit: str, records: list[dict]) -> None:
        text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
        atomic_write_text(self.shard_path(unit), text)

    # ---- the end ------------------------------------------------------------------------
    def finalize(self, units: list[str], scene_split: dict[str, str], resolution: int) -> dict:
        lines: list[str] = []
        counts = {"train": 0, "val": 0}
        for unit in units:
            for rec in read_jsonl(self.shard_path(unit)):
                lines.append(json.dumps(rec, sort_keys=True) + "\n")
                counts[rec["split"]] += 1
        manifest = "".join(lines)
        atomic_write_text(self.root / "manifest.jsonl", manifest)
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "palette": self.palette.name,
            "palette_sha256": self.palette.sha256,
            "resolution": int(resolution),
            "config": self.config,
            "counts": {
                **counts,
                "scenes_train": sum(1 for s in scene_split.values() if s == "train"),
                "scenes_val": sum(1 for s in scene_split.values() if s == "val"),
                "episodes": len(units),
            },
            "scenes": dict(sorted(scene_split.items())),
            "manifest_sha256": hashlib.sha256(manifest.encode()).hexdigest(),
        }
        atomic_write_json(self.root / "dataset.json", meta)
        return meta


# ---- reading -------------------------------------------------------------------------------
# Metres per pixel when neither the pair nor dataset.json says (the mapper's 5 cm cells).
DEFAULT_METRES_PER_PIXEL = 0.05


@dataclass
class Dataset:
    """An opened, validated dataset folder. Pair files are decoded lazily, each with a clear error."""

    root: Path
    meta: dict  # dataset.json
    records: list[dict]
    palette: Palette

    @property
    def resolution(self) -> int:
        return int(self.meta.get("resolution", 0))

    def split(self, name: str | None) -> list[dict]:
        """The records of one split ('train', 'val'); None: all of them."""
        return [r for r in self.records if name is None or r.get("split") == name]

    def has(self, record: dict, key: str) -> bool:
        return bool(record.get(key)) and (self.root / record[key]).exists()

    def read(self, record: dict, key: str) -> np.ndarray:
        """One label grid of a pair (`key`: input, target or truth)."""
        if not record.get(key):
            raise PlmdError(f"{self.root / 'manifest.jsonl'}: pair {record.get('id')} has no {key} map.")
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

    def load_pair(self, record: dict) -> PairImages:
        return PairImages(self.read(record, "input"), self.read(record, "target"),
                          self.read(record, "truth") if record.get("truth") else None)

    def metres_per_pixel(self, record: dict | None = None) -> tuple[float, str]:
        """The map scale and where it came from ('pair', 'dataset.json', 'config' or 'default').

        Collected pairs are crops of different sizes resized to one resolution, so the scale is
        per pair when the manifest records it.
        """
        sources = [("pair", record or {}), ("dataset.json", self.meta), ("config", self.meta.get("config") or {})]
        for where, d in sources:
            value = d.get("metres_per_pixel") if isinstance(d, dict) else None
            if isinstance(value, (int, float)) and value > 0:
                return float(value), where
        return DEFAULT_METRES_PER_PIXEL, "default"


def open_dataset(root: str | os.PathLike, verify: bool = False, palette: str | Palette | None = None) -> Dataset:
    """Read and validate dataset.json + manifest (format, palette checksum, manifest checksum).

    `verify` also checks every pair file against its sha256; `palette`, when given, must be the
    dataset's. Every problem is one PlmdError sentence that names the folder and the fix.
    """
    root = Path(root)
    if not root.is_dir():
        raise PlmdError(f"dataset folder {root} does not exist; create one with plmd collect.")
    meta_path = root / "dataset.json"
    if not meta_path.exists():
        hint = " (collection unfinished: rerun the same plmd collect command)" if (root / CONFIG_FILE).exists() else ""
        raise PlmdError(f"{root} has no dataset.json{hint}; point to a folder written by plmd collect.")
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PlmdError(f"{meta_path} is not valid JSON ({e}); recreate the dataset.") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("format_version") != FORMAT_VERSION:
        raise PlmdError(f"{meta_path} is not a plmd dataset of format version {FORMAT_VERSION}.")
    pal = load_recorded_palette(meta.get("palette", ""), meta.get("palette_sha256"), str(root))
    if palette is not None and load_palette(palette).sha256 != pal.sha256:
        raise PlmdError(f"{root} uses palette '{pal.name}' but '{load_palette(palette).name}' was requested; "
                        "use the dataset's palette or recollect the data.")
    manifest = root / "manifest.jsonl"
    text = manifest.read_text() if manifest.exists() else ""
    if hashlib.sha256(text.encode()).hexdigest() != meta.get("manifest_sha256"):
        raise PlmdError(f"{manifest} does not match dataset.json (edited or truncated); recreate the dataset.")
    records = [json.loads(line) for line in text.splitlines() if line.strip()]
    if verify:
        for rec in records:
            for kind, digest in rec.get("sha256", {}).items():
                if sha256_file(root / rec[kind]) != digest:
                    raise PlmdError(f"{root / rec[kind]} does not match its checksum; recreate the dataset.")
    return Dataset(root=root, meta=meta, records=records, palette=pal)
