"""`plmd complete`: complete a partial visual label map (or a folder of them) with a checkpoint.

Inputs: label-map images or .npy/.npz arrays in any layout (SemExp / PONI one-hot maps, plmd's
tensor, a JSON layout; plmd_cli.labelmap.layouts), decoded into the checkpoint's palette by
category name; categories it lacks become obstacle and are reported."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.core.errors import PlmdError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def register(app: typer.Typer) -> None:
    @app.command("complete")
    def complete_cmd(
        src: Annotated[Path, typer.Argument(help="Partial visual label map (white = unknown), a map tensor, or a folder of them.")],
        out: Annotated[Path, typer.Option("--out", help="Completed label map PNG (a folder when IN is a folder).")],
        checkpoint: Annotated[Optional[Path], typer.Option("--checkpoint", help="Checkpoint folder from `plmd train` (default: the shipped model, or $PLMD_CHECKPOINT).")] = None,
        steps: Annotated[Optional[int], typer.Option(help="Reverse steps (default: the checkpoint's default steps, else T; fewer = strided schedule).")] = None,
        sampler: Annotated[str, typer.Option(help="sde (stochastic) | ode (deterministic).")] = "sde",
        samples: Annotated[int, typer.Option(min=1, help="Completions drawn per map; >1 keeps each cell's most frequent label.")] = 1,
        vector: Annotated[Optional[Path], typer.Option("--vector", help="Also write L^P = [S^P, C^P] as .npz (a folder in folder mode).")] = None,
        device: Annotated[str, typer.Option(help="cpu | cuda.")] = "cpu",
        batch_size: Annotated[int, typer.Option("--batch-size", help="Maps completed together in folder mode.")] = 8,
        crop: Annotated[str, typer.Option(help="auto | content (square around the observed cells + margin) | none (whole map).")] = "auto",
        margin: Annotated[float, typer.Option(help="Content-crop margin, as a fraction of the observed extent per side.")] = 0.25,
        snap: Annotated[bool, typer.Option("--snap", help="Map off-palette input colours to the nearest palette colour.")] = False,
        layout: Annotated[Optional[str], typer.Option("--layout", help="Layout of .npy/.npz inputs: semexp16, poni17, poni23, tensor or a JSON file (default: detected).")] = None,
        mode: Annotated[bool, typer.Option("--mode", help="Write the posterior mode (each cell's most likely label under the first reverse step's belief; categorical and oneshot checkpoints) instead of a sample: the README's best-scoring PLMD map.")] = False,
        obstacle_threshold: Annotated[Optional[float], typer.Option("--obstacle-threshold", help="With --mode: obstacle or object where their summed probability is at least this (0.25 gives the shipped model's best obstacle IoU on training houses; default: the most likely label).")] = None,
        views: Annotated[int, typer.Option("--views", help="With --mode, or a oneshot checkpoint: read the map from the belief averaged over 1, 2, 4 or 8 rotations and flips of the input (8: +0.17 dB for the shipped model's mode on held-out houses; a sample stays one chain).")] = 1,
        precision: Annotated[str, typer.Option(help="auto (bf16 where the CPU/GPU has it, fastest) | fp32 (the same bytes on every machine).")] = "auto",
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Fill the unknown cells of partial label maps; observed cells are kept exactly."""
        from plmd_cli.diffusion.config import default_checkpoint_dir

        checkpoint = checkpoint or default_checkpoint_dir()
        from plmd_cli.diffusion.checkpoint import semantic_trained
        from plmd_cli.diffusion.complete import Completer
        from plmd_cli.labelmap import labels_to_tensor, write_label_map, write_map_tensor
        from plmd_cli.labelmap.io import TENSOR_SUFFIXES
        from plmd_cli.world.topdown_layers import read_map_labels

        if not src.exists():
            raise PlmdError(f"{src} does not exist; give a label map PNG or a folder of them.")
        if obstacle_threshold is not None and not mode:
            raise PlmdError("--obstacle-threshold decides the posterior mode's cells; add --mode.")
        completer = Completer.load(checkpoint, device=device, batch_size=batch_size, crop=crop, crop_margin=margin,
                                   precision=precision, obstacle_threshold=obstacle_threshold, views=views)
        pal = completer.palette
        if views > 1 and not mode and not completer.model.cfg.spec.oneshot:
            raise PlmdError("--views averages the belief the posterior mode is read from; add --mode (a sample is "
                            "one chain in the input's own view).")
        if mode and not (completer.model.cfg.categorical or completer.model.cfg.spec.oneshot):
            raise PlmdError(f"--mode needs a checkpoint with a categorical head or a oneshot one; {checkpoint} has an "
                            "image head (draw --samples K for a per-cell vote instead).")
        if not semantic_trained(completer.config):
            console.print(f"[yellow]warning:[/] {checkpoint} has no finished semantic stage; "
                          "its completions come from an untrained or partly trained network.")
        folder = src.is_dir()
        if folder:
            inputs = sorted(p for p in src.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES + TENSOR_SUFFIXES)
            if not inputs:
                raise PlmdError(f"{src} holds no .png/.jpg/.npy/.npz label maps.")
            if out.exists() and not out.is_dir():
                raise PlmdError(f"--out {out} must be a folder when IN is a folder.")
            outputs = [out / (p.stem + ".png") for p in inputs]
            vectors = [vector / (p.stem + ".npz") for p in inputs] if vector else [None] * len(inputs)
        else:
            if out.suffix.lower() != ".png":
                raise PlmdError(f"--out {out} must be a .png file.")
            if vector is not None and vector.suffix.lower() != ".npz":
                raise PlmdError(f"--vector {vector} must be a .npz file.")
            inputs, outputs, vectors = [src], [out], [vector]
        read = [read_map_labels(p, pal, layout=layout, snap=snap) for p in inputs]
        maps = [m.labels for m in read]
        unmapped: dict[str, int] = {}
        for m in read:
            for k, v in m.unmapped.items():
                unmapped[k] = unmapped.get(k, 0) + v

        t0 = time.perf_counter()
        with progress("completing", len(maps), disable=len(maps) == 1) as advance:
            # Noise is seeded per map position, so results do not depend on --batch-size.
            if mode:
                preds = [c.mode for c in completer.complete_all(maps, steps, sampler, seed, on_batch=advance, samples=samples)]
            else:
                preds = completer.complete_many(maps, steps, sampler, seed, on_batch=advance, samples=samples)
        seconds = time.perf_counter() - t0
        items = []
        for p_in, p_out, p_vec, before, after in zip(inputs, outputs, vectors, maps, preds):
            write_label_map(p_out, after, pal)
            if p_vec is not None:
                write_map_tensor(p_vec, labels_to_tensor(after, pal.n)[: pal.n + 2])
            items.append({"input": str(p_in), "output": str(p_out), "vector": str(p_vec) if p_vec else None,
                          "observed_fraction": round(float((before != 0).mean()), 4),
                          "completed_fraction": round(float((after != 0).mean()), 4)})
        result = {"checkpoint": str(checkpoint), "variant": completer.variant, "sampler": sampler,
                  "steps": steps or completer.default_steps, "samples": samples, "mode": mode,
                  "obstacle_threshold": obstacle_threshold, "views": views, "seed": seed, "maps": len(items), "seconds": round(seconds, 3),
                  "seconds_per_map": round(seconds / len(items), 3), "items": items}

        def human() -> None:
            for it in items:
                console.print(f"{it['input']} -> {it['output']}  observed {it['observed_fraction']:.0%} "
                              f"-> known {it['completed_fraction']:.0%}")
            console.print(f"completed {len(items)} map(s) in {seconds:.2f} s "
                          f"({seconds / len(items):.2f} s each, {result['steps']} steps, {sampler})")
            if unmapped:
                console.print(f"[yellow]categories palette '{pal.name}' lacks were completed as obstacles:[/] "
                              + ", ".join(f"{k} ({v} cells)" for k, v in unmapped.items()))

        emit(result, json_output, human)
