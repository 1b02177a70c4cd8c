"""`plmd palette list|show`: the shipped palettes and their colours."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.table import Table

from plmd_cli.cli.output import JsonOpt, console, emit
from plmd_cli.core.io import atomic_save_png
from plmd_cli.labelmap import list_palettes, load_palette
from plmd_cli.labelmap.legend import legend_image


def _summary(name: str) -> dict:
    p = load_palette(name)
    return {
        "name": p.name,
        "categories": p.n,
        "min_color_distance": round(p.min_color_distance, 2),
        "tolerance": round(p.default_tolerance, 2),
        "sha256": p.sha256,
        "file": p.source,
    }


def register(app: typer.Typer) -> None:
    group = typer.Typer(help="List palettes and show their colours.", no_args_is_help=True)
    app.add_typer(group, name="palette")

    @group.command("list")
    def list_cmd(json_output: JsonOpt = False) -> None:
        """List the shipped palettes."""
        rows = [_summary(n) for n in list_palettes()]

        def human() -> None:
            table = Table("name", "categories", "min colour distance", "decode tolerance", "file")
            for r in rows:
                table.add_row(r["name"], str(r["categories"]), f"{r['min_color_distance']:.1f}", f"{r['tolerance']:.1f}", r["file"])
            console.print(table)

        emit({"palettes": rows}, json_output, human)

    @group.command("show")
    def show_cmd(
        name: Annotated[str, typer.Argument(help="Palette name or palette JSON file.")],
        out: Annotated[Optional[Path], typer.Option("--out", help="Write a legend PNG here.")] = None,
        json_output: JsonOpt = False,
    ) -> None:
        """Show a palette's reserved entries and categories (and draw a legend PNG)."""
        p = load_palette(name)
        result = _summary(name) | {
            "reserved": {k: list(v) for k, v in p.reserved.items()},
            "category_list": [{"index": i, "name": n, "color": list(c)} for i, (n, c) in enumerate(zip(p.categories, p.category_colors))],
            "aliases": p.aliases,
        }
        if out is not None:
            atomic_save_png(out, legend_image(p))
            result["legend"] = str(out)

        def human() -> None:
            table = Table("index", "name", "colour", "rgb", title=f"palette {p.name}: {p.description}")
            for k, c in p.reserved.items():
                table.add_row("-", f"{k} (reserved)", f"[on rgb({c[0]},{c[1]},{c[2]})]      [/]", str(c))
            for i, (n, c) in enumerate(zip(p.categories, p.category_colors)):
                table.add_row(str(i), n, f"[on rgb({c[0]},{c[1]},{c[2]})]      [/]", str(c))
            console.print(table)
            if p.aliases:
                console.print("aliases: " + ", ".join(f"{a} -> {t}" for a, t in sorted(p.aliases.items())))
            if out is not None:
                console.print(f"legend written to {out}")

        emit(result, json_output, human)
