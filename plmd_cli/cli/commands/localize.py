"""`plmd localize PRED.png --goal bed`: rank goal clusters in a (predicted) label map.

The map may be an image or a .npy/.npz array in any layout (plmd_cli.labelmap.layouts); an array
that states its cell size (and origin) gets world x/y on its candidates without --metres-per-pixel."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, console, emit
from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.core.io import atomic_save_png
from plmd_cli.labelmap import DEFAULT_PALETTE, load_palette


def parse_point(text: str, option: str = "--from") -> tuple[float, float]:
    parts = [p.strip() for p in str(text).split(",")]
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise PlmdError(f"{option} must be two comma-separated numbers X,Y, got '{text}'.") from None
    return x, y


def register(app: typer.Typer) -> None:
    @app.command("localize")
    def localize_cmd(
        pred: Annotated[Path, typer.Argument(help="Label map: a .png visual label map or a .npy/.npz map tensor.")],
        goal: Annotated[str, typer.Option("--goal", "-g", help="Goal category name or alias (bed, sofa, plant, tv_monitor...).")],
        palette: Annotated[str, typer.Option("--palette", "-p", help="Palette of the map (name or JSON file).")] = DEFAULT_PALETTE,
        from_: Annotated[
            Optional[str],
            typer.Option(
                "--from",
                help="Reference point X,Y (start or agent): pixel column,row of the image, or metres "
                "when the scale is known (--metres-per-pixel, or a map array that states it; origin at "
                "the image's top-left corner, or the array's stated origin).",
            ),
        ] = None,
        weights: Annotated[str, typer.Option("--weights", help="Score weights DENSITY,SIZE,DISTANCE.")] = "0.5,0.4,0.1",
        min_cluster_size: Annotated[int, typer.Option("--min-cluster-size", min=1, help="Smallest valid cluster, in pixels.")] = 10,
        metres_per_pixel: Annotated[
            Optional[float], typer.Option("--metres-per-pixel", help="Map scale; adds world x/y (metres) to each candidate.")
        ] = None,
        overlay: Annotated[Optional[Path], typer.Option("--overlay", help="Write a PNG with the clusters and the chosen goal.")] = None,
        snap: Annotated[bool, typer.Option("--snap", help="Map off-palette colours to the nearest palette colour.")] = False,
        layout: Annotated[Optional[str], typer.Option("--layout", help="Layout of a .npy/.npz map: semexp16, poni17, poni23, tensor or a JSON file (default: detected).")] = None,
        json_output: JsonOpt = False,
    ) -> None:
        """Cluster the goal's pixels (HDBSCAN) and rank clusters by density, size and distance."""
        from plmd_cli.localize import ClusterWeights, LocalizeConfig, localize

        w = ClusterWeights.parse(weights)
        pal = load_palette(palette)
        pal.category_index(goal)  # fail on a bad goal name before reading the map
        if not pred.exists():
            raise PlmdError(f"{pred} does not exist; pass the path of a label map PNG or map tensor.")
        if metres_per_pixel is not None and not metres_per_pixel > 0:
            raise PlmdError(f"--metres-per-pixel must be positive, got {metres_per_pixel}.")
        from plmd_cli.world.topdown_layers import read_map_labels

        m = read_map_labels(pred, pal, layout=layout, snap=snap)
        labels = m.labels
        h, wd = labels.shape
        scale = metres_per_pixel or m.metres_per_pixel
        origin = m.origin if metres_per_pixel is None else (0.0, 0.0)
        grid = GridSpec(h, wd, scale, origin[0], origin[1]) if scale else None

        reference_rc = None
        if from_ is not None:
            x, y = parse_point(from_)
            if grid is not None:
                reference_rc = ((y - grid.origin_y) / grid.metres_per_pixel, (x - grid.origin_x) / grid.metres_per_pixel)
            else:
                reference_rc = (y, x)
            if not (0 <= reference_rc[0] < h and 0 <= reference_rc[1] < wd):
                raise PlmdError(f"--from {from_} lies outside the {wd}x{h} map.")

        result = localize(labels, pal, goal, reference_rc, w, LocalizeConfig(min_cluster_size=min_cluster_size), grid)
        if overlay is not None:
            from plmd_cli.localize.overlay import overlay_image

            atomic_save_png(overlay, overlay_image(labels, pal, result, reference_rc))

        out = {
            "input": str(pred),
            "palette": pal.name,
            "goal": goal,
            "category": pal.categories[result.category],
            "height": h,
            "width": wd,
            "goal_pixels": result.goal_pixels,
            "layout": m.layout,
            "metres_per_pixel": scale,
            "reference_rc": list(reference_rc) if reference_rc is not None else None,
            "weights": {"density": w.density, "size": w.size, "distance": w.distance},
            "found": bool(result.candidates),
            "candidates": [c.to_dict() for c in result.candidates],
            "overlay": str(overlay) if overlay is not None else None,
        }

        def human() -> None:
            name = pal.categories[result.category]
            if not result.candidates:
                console.print(
                    f"no valid '{name}' cluster in {pred} ({result.goal_pixels} goal pixels); "
                    "a navigator would fall back to its own exploration."
                )
            else:
                console.print(f"{len(result.candidates)} '{name}' cluster(s) in {pred}, best first:")
                for i, c in enumerate(result.candidates):
                    t = c.terms
                    dist = "-" if t["distance"] is None else f"{t['distance']:.2f}"
                    where = f"row {c.row}, col {c.col}"
                    if c.world_xy is not None:
                        where += f" (x {c.world_xy[0]:.2f} m, y {c.world_xy[1]:.2f} m)"
                    console.print(
                        f"  #{i + 1} {where}: score {c.score:.3f} = density {t['density']:.2f}, "
                        f"size {t['size']:.2f}, distance {dist}; {c.size} px"
                    )
            if overlay is not None:
                console.print(f"overlay: {overlay}")

        emit(out, json_output, human)
