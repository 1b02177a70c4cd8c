"""`plmd collect`: explore scenes with FBE and write the label-map dataset (or import saved maps)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress


def register(app: typer.Typer) -> None:
    @app.command("collect")
    def collect_cmd(
        out: Annotated[Path, typer.Option("--out", help="Dataset folder to write (resumed if it holds a partial run).")],
        scenes: Annotated[int, typer.Option("--scenes", help="Number of procedural houses (generate_house(seed + i)).")] = 10,
        scene_dir: Annotated[Optional[Path], typer.Option("--scene-dir", help="Use every scene in this folder instead of procedural houses.")] = None,
        family: Annotated[str, typer.Option("--family", help="Generator family of the procedural houses (`plmd scenes families`): default, large, varied, apartment, loft.")] = "default",
        from_maps: Annotated[Optional[Path], typer.Option("--from-maps", help="Import folders of saved label-map sequences instead of exploring.")] = None,
        steps: Annotated[int, typer.Option("--steps", help="FBE steps per episode (F); the map at step F is the target.")] = 500,
        every: Annotated[int, typer.Option("--every", help="Snapshot interval in steps.")] = 25,
        resolution: Annotated[int, typer.Option("--resolution", help="Pair size in pixels (paper: 256).")] = 128,
        semantics: Annotated[str, typer.Option("--semantics", help="noisy (segmentation stand-in) or gt (fbe only).")] = "noisy",
        explorer: Annotated[str, typer.Option("--explorer", help="fbe: rendered frontier exploration; paths2d: shortest-path walks with 2-D ray-cast views of the true map (PONI-style, ~15x faster, true labels).")] = "fbe",
        palette: Annotated[str, typer.Option("--palette", help="Palette name or JSON file.")] = "plmd",
        episodes_per_scene: Annotated[int, typer.Option("--episodes-per-scene", help="Random starts per scene.")] = 1,
        augment: Annotated[int, typer.Option("--augment", help="Views per snapshot: 1 = unrotated only; each extra view is a random rotation + flip.")] = 1,
        min_pixels: Annotated[int, typer.Option("--min-pixels", help="Drop pairs whose input has fewer observed pixels.")] = 100,
        val_fraction: Annotated[float, typer.Option("--val-fraction", help="Share of scenes held out for validation.")] = 0.2,
        snap_colors: Annotated[bool, typer.Option("--snap-colors", help="--from-maps: snap colours not in the palette to the nearest entry.")] = False,
        layout: Annotated[Optional[str], typer.Option("--layout", help="Layout of .npy/.npz maps (--scene-dir, --from-maps): semexp16, poni17, poni23, tensor or a JSON file (default: detected).")] = None,
        metres_per_pixel: Annotated[Optional[float], typer.Option("--metres-per-pixel", help="Cell size of maps that state none (--scene-dir, --from-maps); a scale.json in a --from-maps folder overrides it there.")] = None,
        split_file: Annotated[Optional[Path], typer.Option("--split-file", help="Text file naming the held-out (val) scenes, one per line; replaces --val-fraction.")] = None,
        workers: Annotated[int, typer.Option("--workers", help="Worker processes (results do not depend on it).")] = 1,
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Explore scenes with frontier-based exploration and write (partial map, complete map) pairs."""
        from plmd_cli.core.errors import PlmdError
        from plmd_cli.data.pairs import read_split_file

        val_scenes = read_split_file(split_file) if split_file is not None else None
        split_source = f"--split-file {split_file}"
        if from_maps is not None:
            if scene_dir is not None:
                raise PlmdError("--from-maps and --scene-dir exclude each other; give one source.")
            from plmd_cli.data.from_maps import FromMapsConfig, import_maps

            cfg = FromMapsConfig(source=str(from_maps), seed=seed, resolution=resolution, palette=palette,
                                 augment=augment, min_pixels=min_pixels, val_fraction=val_fraction,
                                 snap_colors=snap_colors, layout=layout, metres_per_pixel=metres_per_pixel,
                                 val_scenes=val_scenes)

            result = import_maps(cfg, out, progress=lambda total: progress("importing episodes", total, disable=json_output),
                                 split_source=split_source)
        else:
            from plmd_cli.data.collect import CollectConfig, collect

            cfg = CollectConfig(
                scenes=scenes, scene_dir=str(scene_dir) if scene_dir is not None else None, seed=seed,
                steps=steps, every=every, resolution=resolution, semantics=semantics, palette=palette,
                episodes_per_scene=episodes_per_scene, augment=augment, min_pixels=min_pixels,
                val_fraction=val_fraction, layout=layout, metres_per_pixel=metres_per_pixel, val_scenes=val_scenes,
                explorer=explorer, family=family,
            )
            result = collect(cfg, out, workers=workers,
                             progress=lambda total: progress("collecting episodes", total, disable=json_output),
                             split_source=split_source)

        def human() -> None:
            c = result["counts"]
            console.print(
                f"[bold]{result['out']}[/]: {c['train']} train / {c['val']} val pairs from "
                f"{c['scenes_train']} + {c['scenes_val']} scenes"
                + (f", {result['resumed_units']} episodes resumed" if result.get("resumed_units") else "")
                + (f", mean explored fraction {result['mean_explored_fraction']:.2f}"
                   if result.get("mean_explored_fraction") is not None else "")
            )
            for name, q in result.get("scene_quality", {}).items():
                if q["pieces"] > 1:
                    console.print(f"  {name}: {q['navigable_m2']} m2 navigable in {q['pieces']} pieces "
                                  f"({', '.join(map(str, q['piece_m2']))} m2); episodes start in the largest")
            if result.get("unscaled_episodes"):
                n = len(result["unscaled_episodes"])
                console.print(f"[yellow]warning:[/] {n} episode(s) state no map scale (e.g. {result['unscaled_episodes'][0]}), "
                              "so their pairs carry no metres_per_pixel and plmd evaluate will not score their goal hits; "
                              "pass --metres-per-pixel or put a scale.json in their folder.")
            if result.get("unmapped_categories"):
                console.print(f"[yellow]categories missing from palette '{palette}' became obstacles:[/] "
                              + ", ".join(f"{k} ({v} cells)" for k, v in result["unmapped_categories"].items()))

        emit(result, json_output, human)
