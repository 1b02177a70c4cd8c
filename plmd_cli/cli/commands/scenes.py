"""`plmd scenes generate|families|show|export`: procedural houses, their true top-down label maps, and
their maps in another stack's array layout (SemExp / PONI one-hot, plmd's tensor, JSON)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import numpy as np
import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.core.errors import PlmdError


def _range(text: str | None, option: str) -> tuple[float, float] | None:
    """'LOW,HIGH' -> (low, high); generate_house checks the values."""
    if text is None:
        return None
    try:
        low, high = (float(v) for v in text.split(","))
    except ValueError:
        raise PlmdError(f"{option} {text!r} is not LOW,HIGH (two numbers, e.g. 0.5,1.5).") from None
    return low, high


def register(app: typer.Typer) -> None:
    group = typer.Typer(help="Generate procedural houses and draw scenes' top-down label maps.", no_args_is_help=True)
    app.add_typer(group, name="scenes")

    @group.command("generate")
    def generate_cmd(
        out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the house JSON files.")],
        count: Annotated[int, typer.Option("--count", "-n", help="Number of houses.", min=1)] = 10,
        seed: SeedOpt = 0,
        family: Annotated[Optional[str], typer.Option("--family", help="A named house family (`plmd scenes families`: default, large, varied, apartment, loft); sets the area, room and style options, which the options below override.")] = None,
        min_area: Annotated[Optional[float], typer.Option("--min-area", help="Smallest footprint, m2 (default 40, or the family's).")] = None,
        max_area: Annotated[Optional[float], typer.Option("--max-area", help="Largest footprint, m2 (default 250, or the family's).")] = None,
        max_rooms: Annotated[Optional[int], typer.Option("--max-rooms", help="Most rooms a house is cut into (default 10, or the family's).")] = None,
        shape: Annotated[Optional[str], typer.Option("--shape", help="rect, L or U (default: random).")] = None,
        corridors: Annotated[Optional[float], typer.Option("--corridors", help="Chance that a cut of 3+ rooms leaves a corridor (0.9-2.0 m) between its halves (default 0).")] = None,
        open_plan: Annotated[Optional[float], typer.Option("--open-plan", help="Chance that the wall between two of living room / kitchen / dining room is not built (default 0).")] = None,
        merge_rooms: Annotated[Optional[float], typer.Option("--merge-rooms", help="Chance that a bedroom, office or dining room joins a neighbour: L- and T-shaped rooms (default 0).")] = None,
        clutter: Annotated[Optional[str], typer.Option("--clutter", help="LOW,HIGH: range of the house's extra pieces per 10 m2, mostly unlabelled (default 0,0).")] = None,
        wall_tv: Annotated[Optional[float], typer.Option("--wall-tv", help="Chance that a tv hangs on the wall instead of standing on furniture (default 0).")] = None,
        overwrite: Annotated[bool, typer.Option("--overwrite", help="Rewrite houses that already exist.")] = False,
        json_output: JsonOpt = False,
    ) -> None:
        """Write COUNT seeded houses (seeds SEED..SEED+COUNT-1) as JSON; existing files are kept (resumable)."""
        from plmd_cli.core.io import atomic_write_json
        from plmd_cli.world.layout import generate_house

        if out.exists() and not out.is_dir():
            raise PlmdError(f"--out {out} is a file; give a folder for the house JSON files.")
        from plmd_cli.world.families import DEFAULT_FAMILY, family_options, house_name

        options = {"min_area": 40.0, "max_area": 250.0, "max_rooms": 10} | (family_options(family) if family else {})
        given = {"min_area": min_area, "max_area": max_area, "max_rooms": max_rooms, "corridors": corridors,
                 "open_plan": open_plan, "merge_rooms": merge_rooms, "clutter": _range(clutter, "--clutter"), "wall_tv": wall_tv}
        options |= {k: v for k, v in given.items() if v is not None} | {"shape": shape}
        generate_house(seed, **options, furnish=False)  # validates the options before any work
        out.mkdir(parents=True, exist_ok=True)
        # hidden, so a folder of houses holds only scenes (plmd collect --scene-dir loads every file)
        atomic_write_json(out / ".scenes-config.json", {"count": count, "seed": seed, **options})
        written, kept, rows = 0, 0, []
        with progress("houses", count) as advance:
            for i in range(count):
                s = seed + i
                path = out / f"{house_name(s, family or DEFAULT_FAMILY)}.json"  # house-008000, house-loft-008000
                if path.exists() and not overwrite:
                    kept += 1
                    advance(1, status=f"kept {path.name}")
                    continue
                house = generate_house(s, **options)
                house.save(path)
                written += 1
                rows.append({"file": path.name, "shape": house.shape, "area_m2": round(house.area, 1),
                             "rooms": len(house.rooms), "objects": len(house.objects)})
                advance(1, status=path.name)
        result = {"out": str(out), "written": written, "kept": kept, "houses": rows}
        emit(result, json_output, lambda: console.print(f"wrote {written} houses to {out} (kept {kept} existing)"))

    @group.command("families")
    def families_cmd(json_output: JsonOpt = False) -> None:
        """The named house families and the generator options each sets (`--family` of `scenes generate` and `collect`)."""
        from plmd_cli.world.families import HOUSE_FAMILIES, TRAINING_FAMILIES

        rows = [{"family": name, "training": name in TRAINING_FAMILIES, "options": opts} for name, opts in HOUSE_FAMILIES.items()]

        def human() -> None:
            for r in rows:
                opts = ", ".join(f"{k}={v}" for k, v in r["options"].items()) or "generate_house's defaults"
                console.print(f"{r['family']:<10} {'' if r['training'] else '(held out of training) '}{opts}")

        emit({"families": rows}, json_output, human)

    @group.command("show")
    def show_cmd(
        scene: Annotated[Path, typer.Argument(help="Scene: house .json, mesh (.glb/.obj/.ply) or top-down map (.npy/.npz one-hot, or a label-map .png).")],
        out: Annotated[Path, typer.Option("--out", "-o", help="Output PNG.")],
        palette: Annotated[str, typer.Option("--palette", "-p", help="Palette name or JSON file.")] = "plmd",
        rooms: Annotated[bool, typer.Option("--rooms", help="Write room names on the map (implies --scale 3 unless given).")] = False,
        scale: Annotated[int, typer.Option("--scale", help="Pixels per 5 cm cell (0 = auto: 1, or 3 with --rooms).", min=0, max=8)] = 0,
        layout: Annotated[Optional[str], typer.Option("--layout", help="Layout of a .npy/.npz map: semexp16, poni17, poni23, tensor or a JSON file (default: detected).")] = None,
        metres_per_pixel: Annotated[Optional[float], typer.Option("--metres-per-pixel", help="Cell size of a top-down map that states none (a .png: 0.05).")] = None,
        json_output: JsonOpt = False,
    ) -> None:
        """Draw the scene's true top-down label map (row 0 = smallest y, as all plmd label maps);
        for a top-down map, also its quality report (navigable area, footprint, pieces)."""
        from plmd_cli.core.io import atomic_save_png
        from plmd_cli.labelmap import labels_to_rgb, load_palette
        from plmd_cli.world.sources import load_scene

        if out.suffix.lower() != ".png":
            raise PlmdError(f"--out {out} must end in .png.")
        pal = load_palette(palette)
        sc = load_scene(scene, layout=layout, metres_per_pixel=metres_per_pixel)
        labels = sc.topdown_labels(pal)
        k = scale or (3 if rooms else 1)
        img = labels_to_rgb(labels, pal)
        if k > 1:
            img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
        if rooms and sc.room_map is not None:
            img = _draw_room_names(img, sc, k)
        atomic_save_png(out, np.ascontiguousarray(img))
        result = {"scene": str(scene), "out": str(out), "palette": pal.name, **sc.summary()}

        def human() -> None:
            console.print(f"{out}: {sc.name}, {labels.shape[1]}x{labels.shape[0]} cells, {len(sc.instances)} objects, "
                          f"{result['navigable_m2']} m2 navigable")
            q = result.get("quality")
            if q:
                console.print(f"  map quality: {q['navigable_m2']} m2 navigable of a {q['footprint_m2']} m2 footprint "
                              f"({q['navigable_share']:.0%}), {q['pieces']} piece(s) {q['piece_m2']} m2, episodes start in "
                              f"the largest; speckle closed {q.get('speckle_filled_m2', 0)} m2")

        emit(result, json_output, human)

    @group.command("export")
    def export_cmd(
        scene: Annotated[Path, typer.Argument(help="Scene: house .json (or any scene plmd loads).")],
        out: Annotated[Path, typer.Option("--out", "-o", help="Output .npy (bare array) or .npz (array + cell size, origin, layout).")],
        layout: Annotated[str, typer.Option("--layout", help="semexp16, poni17, poni23, tensor or a JSON layout file.")] = "semexp16",
        speckle: Annotated[float, typer.Option("--speckle", help="Share of navigable cells dropped at random, as a sampled navmesh leaves them.")] = 0.05,
        palette: Annotated[str, typer.Option("--palette", "-p", help="Palette whose categories the layout's names are matched against (and of `tensor`).")] = "plmd",
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Write a scene's true map in another stack's array layout: for semexp16 / poni the
        navigable layer is the floor eroded by the agent radius, speckled as SemExp's is."""
        from plmd_cli.labelmap import get_layout, load_palette
        from plmd_cli.world.sources import load_scene
        from plmd_cli.world.topdown import export_layout, write_layout_file

        if out.suffix.lower() not in (".npy", ".npz"):
            raise PlmdError(f"--out {out} must end in .npy or .npz.")
        pal = load_palette(palette)
        lay = get_layout(layout, pal)
        sc = load_scene(scene)
        array, info = export_layout(sc, lay, speckle=speckle, seed=seed, palette=pal)
        write_layout_file(out, array, lay, sc.grid)
        res = sc.grid.metres_per_pixel
        nav = [i for i, r in enumerate(lay.channels) if r == "navigable"]
        result = {"scene": str(scene), "out": str(out), "layout": lay.name, "channels": list(lay.channels),
                  "shape": list(array.shape), "metres_per_pixel": res, "origin": [sc.grid.origin_x, sc.grid.origin_y],
                  "speckle": speckle, "seed": seed, "unexported_categories": info["unexported"],
                  "navigable_m2": round(float(array[nav[0]].sum()) * res * res, 2) if nav else None}

        def human() -> None:
            console.print(f"wrote {out}: {sc.name} in layout {lay.name}, {array.shape[0]} x {array.shape[1]} x "
                          f"{array.shape[2]}, {res} m per cell"
                          + (f", {result['navigable_m2']} m2 navigable after speckle" if nav else ""))
            if info["unexported"]:
                console.print(f"[yellow]categories layout '{lay.name}' has no channel for (drawn as obstacle):[/] "
                              + ", ".join(f"{k} ({v} cells)" for k, v in info["unexported"].items()))

        emit(result, json_output, human)


def _draw_room_names(img: np.ndarray, scene, k: int) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    font = ImageFont.load_default()
    for idx, name in enumerate(scene.room_names):
        rr, cc = np.nonzero(scene.room_map == idx)
        if len(rr) == 0:
            continue
        x, y = float(cc.mean()) * k, float(rr.mean()) * k
        box = draw.textbbox((0, 0), name, font=font)
        w, h = box[2] - box[0], box[3] - box[1]
        draw.rectangle((x - w / 2 - 2, y - h / 2 - 2, x + w / 2 + 2, y + h / 2 + 3), fill=(255, 255, 255))
        draw.text((x - w / 2, y - h / 2), name, fill=(0, 0, 0), font=font)
    return np.asarray(im)
