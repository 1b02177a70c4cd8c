"""`plmd maps convert|info`: move label maps between tensors, PNGs and palettes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from plmd_cli.cli.output import JsonOpt, console, emit
from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    DEFAULT_PALETTE,
    FREE,
    OBSTACLE,
    UNKNOWN,
    labels_to_tensor,
    load_palette,
    read_label_map,
    remap_labels,
    write_label_map,
    write_map_tensor,
)
from plmd_cli.labelmap.io import TENSOR_SUFFIXES

IMAGE_SUFFIXES = (".png",)

PaletteOpt = Annotated[str, typer.Option("--palette", "-p", help="Palette of the input (name or JSON file).")]
SnapOpt = Annotated[bool, typer.Option("--snap", help="Map colours outside the tolerance to the nearest palette colour.")]


def label_counts(labels: np.ndarray, palette) -> dict:
    total = labels.size
    counts = {
        "unknown": int((labels == UNKNOWN).sum()),
        "free": int((labels == FREE).sum()),
        "obstacle": int((labels == OBSTACLE).sum()),
    }
    cats = {}
    for k, name in enumerate(palette.categories):
        c = int((labels == CATEGORY_BASE + k).sum())
        if c:
            cats[name] = c
    return {"height": int(labels.shape[0]), "width": int(labels.shape[1]),
            "observed_fraction": round(1 - counts["unknown"] / max(total, 1), 4), **counts, "categories": cats}


def register(app: typer.Typer) -> None:
    group = typer.Typer(help="Convert and inspect label maps.", no_args_is_help=True)
    app.add_typer(group, name="maps")

    @group.command("convert")
    def convert_cmd(
        src: Annotated[Path, typer.Argument(help="Input: .png/.jpg visual label map or .npy/.npz map tensor.")],
        dst: Annotated[Path, typer.Argument(help="Output: .png visual label map or .npy/.npz map tensor.")],
        palette: PaletteOpt = DEFAULT_PALETTE,
        to_palette: Annotated[Optional[str], typer.Option("--to-palette", help="Re-express the map in this palette.")] = None,
        snap: SnapOpt = False,
        json_output: JsonOpt = False,
    ) -> None:
        """Convert between map tensors and visual label maps, and between palettes."""
        src_pal = load_palette(palette)
        dst_pal = load_palette(to_palette) if to_palette else src_pal
        suffix = dst.suffix.lower()
        if suffix not in IMAGE_SUFFIXES + TENSOR_SUFFIXES:
            raise PlmdError(f"{dst}: write label maps as .png, or map tensors as .npy/.npz.")
        labels = read_label_map(src, src_pal, snap=snap)
        dropped: dict[str, int] = {}
        if dst_pal.sha256 != src_pal.sha256:
            labels, dropped = remap_labels(labels, src_pal, dst_pal)
        if suffix in TENSOR_SUFFIXES:
            write_map_tensor(dst, labels_to_tensor(labels, dst_pal.n))
        else:
            write_label_map(dst, labels, dst_pal)
        result = {"input": str(src), "output": str(dst), "palette": src_pal.name, "to_palette": dst_pal.name,
                  "unmapped_categories": dropped, **label_counts(labels, dst_pal)}

        def human() -> None:
            console.print(f"wrote {dst} ({labels.shape[1]}x{labels.shape[0]}, palette {dst_pal.name}, "
                          f"{result['observed_fraction']:.0%} observed)")
            if dropped:
                console.print(f"[yellow]categories missing from '{dst_pal.name}' became obstacles:[/] "
                              + ", ".join(f"{k} ({v} cells)" for k, v in dropped.items()))

        emit(result, json_output, human)

    @group.command("info")
    def info_cmd(
        src: Annotated[Path, typer.Argument(help="Visual label map or map tensor.")],
        palette: PaletteOpt = DEFAULT_PALETTE,
        snap: SnapOpt = False,
        json_output: JsonOpt = False,
    ) -> None:
        """Size, observed fraction and cells per category of a label map."""
        pal = load_palette(palette)
        result = {"input": str(src), "palette": pal.name, **label_counts(read_label_map(src, pal, snap=snap), pal)}

        def human() -> None:
            console.print(f"{src}: {result['width']}x{result['height']}, {result['observed_fraction']:.1%} observed, "
                          f"free {result['free']}, obstacle {result['obstacle']} cells")
            for name, c in result["categories"].items():
                console.print(f"  {name}: {c} cells")

        emit(result, json_output, human)
