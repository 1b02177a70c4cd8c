"""`plmd maps convert|info|layouts`: move label maps between arrays, PNGs, layouts and palettes.

Inputs are label-map images or .npy/.npz arrays in any layout (plmd_cli.labelmap.layouts:
SemExp / PONI one-hot maps, plmd's tensor, a JSON layout), detected from the channel count
unless --layout names it; categories map to the palette by name and alias, and the ones the
palette lacks become obstacle (reported). A .npz output keeps the cell size the input states."""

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
    get_layout,
    labels_to_tensor,
    list_layouts,
    load_palette,
    remap_labels,
    write_label_map,
    write_map_tensor,
)
from plmd_cli.labelmap.io import TENSOR_SUFFIXES

IMAGE_SUFFIXES = (".png",)

PaletteOpt = Annotated[str, typer.Option("--palette", "-p", help="Palette of the input (name or JSON file).")]
SnapOpt = Annotated[bool, typer.Option("--snap", help="Map colours outside the tolerance to the nearest palette colour.")]
LayoutOpt = Annotated[Optional[str], typer.Option(
    "--layout", help="Layout of a .npy/.npz input: semexp16, poni17, poni23, tensor or a JSON file (default: detected).")]


def report_categories(renamed: dict[str, str], unmapped: dict[str, int]) -> None:
    """Tell the user which categories were renamed into the palette and which became obstacle."""
    if renamed:
        console.print("categories renamed into the palette: " + ", ".join(f"{a} -> {b}" for a, b in renamed.items()))
    if unmapped:
        console.print("[yellow]categories the palette lacks became obstacles:[/] "
                      + ", ".join(f"{k} ({v} cells)" for k, v in unmapped.items()))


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
        layout: LayoutOpt = None,
        json_output: JsonOpt = False,
    ) -> None:
        """Convert between map arrays (any layout) and visual label maps, and between palettes."""
        from plmd_cli.world.topdown_layers import read_map_labels

        src_pal = load_palette(palette)
        dst_pal = load_palette(to_palette) if to_palette else src_pal
        suffix = dst.suffix.lower()
        if suffix not in IMAGE_SUFFIXES + TENSOR_SUFFIXES:
            raise PlmdError(f"{dst}: write label maps as .png, or map tensors as .npy/.npz.")
        m = read_map_labels(src, src_pal, layout=layout, snap=snap)
        labels = m.labels
        dropped: dict[str, int] = dict(m.unmapped)
        if dst_pal.sha256 != src_pal.sha256:
            labels, more = remap_labels(labels, src_pal, dst_pal)
            for k, v in more.items():
                dropped[k] = dropped.get(k, 0) + v
        if suffix in TENSOR_SUFFIXES:
            write_map_tensor(dst, labels_to_tensor(labels, dst_pal.n), metres_per_pixel=m.metres_per_pixel,
                             origin=m.origin if m.layout is not None else None)
        else:
            write_label_map(dst, labels, dst_pal)
        result = {"input": str(src), "output": str(dst), "palette": src_pal.name, "to_palette": dst_pal.name,
                  **m.to_dict(), "unmapped_categories": dropped, **label_counts(labels, dst_pal)}

        def human() -> None:
            scale = f", {m.metres_per_pixel} m per pixel" if m.metres_per_pixel else ""
            console.print(f"wrote {dst} ({labels.shape[1]}x{labels.shape[0]}, palette {dst_pal.name}, "
                          f"{result['observed_fraction']:.0%} observed"
                          + (f", from layout {m.layout}" if m.layout else "") + f"{scale})")
            report_categories(m.renamed, dropped)

        emit(result, json_output, human)

    @group.command("info")
    def info_cmd(
        src: Annotated[Path, typer.Argument(help="Visual label map or map tensor.")],
        palette: PaletteOpt = DEFAULT_PALETTE,
        snap: SnapOpt = False,
        layout: LayoutOpt = None,
        json_output: JsonOpt = False,
    ) -> None:
        """Size, observed fraction, cells per category, layout and scale of a label map or map array."""
        from plmd_cli.world.topdown_layers import read_map_labels

        pal = load_palette(palette)
        m = read_map_labels(src, pal, layout=layout, snap=snap)
        result = {"input": str(src), "palette": pal.name, **m.to_dict(), **label_counts(m.labels, pal)}

        def human() -> None:
            console.print(f"{src}: {result['width']}x{result['height']}, {result['observed_fraction']:.1%} observed, "
                          f"free {result['free']}, obstacle {result['obstacle']} cells")
            if m.layout:
                scale = f"{m.metres_per_pixel} m per pixel ({m.scale_source})" if m.metres_per_pixel else "no stated scale"
                console.print(f"  layout {m.layout}, {scale}")
            if m.quality:
                q = m.quality
                console.print(f"  navigable {q['navigable_m2']} m2 of a {q['footprint_m2']} m2 footprint "
                              f"({q['navigable_share']:.0%}) in {q['pieces']} piece(s)")
            for name, c in result["categories"].items():
                console.print(f"  {name}: {c} cells")
            report_categories(m.renamed, m.unmapped)

        emit(result, json_output, human)

    @group.command("layouts")
    def layouts_cmd(
        palette: PaletteOpt = DEFAULT_PALETTE,
        json_output: JsonOpt = False,
    ) -> None:
        """The registered map-array layouts: channels, cell size, whether the navigable layer is eroded."""
        pal = load_palette(palette)
        rows = [get_layout(name, pal).to_dict() for name in list_layouts()]
        result = {"palette": pal.name, "layouts": rows}

        def human() -> None:
            for r in rows:
                scale = f"{r['metres_per_pixel']} m" if r["metres_per_pixel"] else "no stated cell size"
                eroded = f", navigable eroded by {r['navigable_eroded_m']} m" if r["navigable_eroded_m"] else ""
                console.print(f"[bold]{r['name']}[/] ({len(r['channels'])} channels, {scale}{eroded}): {r['description']}")
                console.print("  " + ", ".join(r["channels"]))

        emit(result, json_output, human)
