"""`plmd evaluate --data DATA [--checkpoint CKPT]`: map quality on held-out pairs vs baselines."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.core.errors import PlmdError


HEADERS = {"psnr": "PSNR", "psnr_full": "PSNR map", "obstacle_iou": "obs IoU",
           "semantic_miou": "mIoU", "boundary_f1": "bF1", "accuracy": "acc", "accuracy_all": "acc +out"}


def _variants(text: str | None) -> tuple[str, ...]:
    if not text:
        return ()
    return tuple(v.strip() for v in text.split(",") if v.strip())


def register(app: typer.Typer) -> None:
    @app.command("evaluate")
    def evaluate_cmd(
        data: Annotated[Path, typer.Option("--data", help="Dataset folder written by plmd collect.")],
        checkpoint: Annotated[
            Optional[Path], typer.Option("--checkpoint", help="Model folder from plmd train; omit to score baselines only.")
        ] = None,
        oneshot: Annotated[
            Optional[Path], typer.Option("--oneshot", help="Checkpoint of the learned baseline (plmd train --variant oneshot) to score beside PLMD.")
        ] = None,
        split: Annotated[str, typer.Option("--split", help="Which split to score.")] = "val",
        variants: Annotated[
            Optional[str],
            typer.Option("--variants", help="Comma list of plmd, plmd_mode (its posterior mode), oneshot, unknown, free, nn_top1, nn_top5_oracle, chance, layout_oracle, walls_oracle (default: all available but the two layout oracles: goal hits from furniture redraws of the embedded houses with their rooms, or only their walls, known; ~20 s per house)."),
        ] = None,
        limit: Annotated[Optional[int], typer.Option("--limit", min=1, help="Score only the first N pairs.")] = None,
        out: Annotated[Optional[Path], typer.Option("--out", help="Run folder (default runs/eval-<dataset>-<split>).")] = None,
        steps: Annotated[Optional[int], typer.Option("--steps", min=1, help="Sampling steps (default: the checkpoint's default steps, else its T).")] = None,
        sampler: Annotated[str, typer.Option("--sampler", help="Reverse process: sde or ode.")] = "sde",
        samples: Annotated[int, typer.Option("--samples", min=1, help="Completions per pair; >1 scores their per-cell vote.")] = 1,
        metres_per_pixel: Annotated[
            Optional[float], typer.Option("--metres-per-pixel", help="Map scale for the 1 m goal hit (default: from dataset.json).")
        ] = None,
        retrieval_pool: Annotated[int, typer.Option("--retrieval-pool", min=1, help="Max TRAIN targets searched by nn baselines.")] = 1000,
        retrieval_data: Annotated[
            Optional[Path], typer.Option("--retrieval-data", help="Dataset whose TRAIN pairs the nn baselines retrieve from (default: --data's own), e.g. to score a folder of new houses.")
        ] = None,
        reference: Annotated[str, typer.Option("--reference", help="Score against 'truth' (the scene's true layout, when recorded) or 'target' (the explored map at step F, the paper's ground truth).")] = "truth",
        examples: Annotated[int, typer.Option("--examples", min=0, help="Pairs drawn in grid.png.")] = 4,
        precision: Annotated[str, typer.Option(help="Sampling precision: auto (bf16 where available) | fp32.")] = "auto",
        obstacle_threshold: Annotated[Optional[float], typer.Option("--obstacle-threshold", help="The posterior mode's and the oneshot baseline's map: obstacle or object where their summed probability is at least this (0.25: the IoU-optimal rule on training houses; default: each cell's most likely label).")] = None,
        oracle_furnishings: Annotated[int, typer.Option("--oracle-furnishings", min=1, help="Furniture redraws per house behind the layout oracles' goal probabilities.")] = 32,
        views: Annotated[int, typer.Option("--views", help="The learned models' beliefs (posterior mode, goal probabilities, the oneshot map) averaged over 1, 2, 4 or 8 rotations and flips of the input (8: the shipped model's mode +0.17 dB, +0.015 mIoU on the held-out houses).")] = 1,
        noise: Annotated[str, typer.Option("--noise", help="per-pair: each pair's noise from (seed, pair id); shared: one draw for every pair (records before 2026-12-21).")] = "per-pair",
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Score completions on unknown cells (PSNR, obstacle IoU, semantic mIoU, boundary F1, goal hits)."""
        from plmd_cli.report.evaluate import METRIC_KEYS, EvaluateConfig, evaluate

        if metres_per_pixel is not None and not metres_per_pixel > 0:
            raise PlmdError(f"--metres-per-pixel must be positive, got {metres_per_pixel}.")
        for name, path in (("--checkpoint", checkpoint), ("--oneshot", oneshot)):
            if path is not None and not path.exists():
                raise PlmdError(f"{name} {path} does not exist; train one with plmd train.")
        if retrieval_data is not None and not retrieval_data.exists():
            raise PlmdError(f"--retrieval-data {retrieval_data} does not exist; collect one with plmd collect.")
        cfg = EvaluateConfig(
            data=str(data),
            checkpoint=str(checkpoint) if checkpoint else None,
            oneshot=str(oneshot) if oneshot else None,
            split=split,
            variants=_variants(variants),
            limit=limit,
            steps=steps,
            sampler=sampler,
            samples=samples,
            precision=precision,
            seed=seed,
            noise=noise,
            metres_per_pixel=metres_per_pixel,
            retrieval_pool=retrieval_pool,
            retrieval_data=str(retrieval_data) if retrieval_data else None,
            reference=reference,
            examples=examples,
            obstacle_threshold=obstacle_threshold,
            views=views,
            oracle_furnishings=oracle_furnishings,
        )
        cfg.resolved_variants()  # reject bad --variants before touching the data
        out_dir = out or Path("runs") / f"eval-{data.resolve().name}-{split}"

        doc = evaluate(cfg, out_dir, progress=progress)  # the bar is on stderr, so --json stays clean

        summary = {k: v for k, v in doc.items() if k != "records"}
        summary["out"] = str(out_dir)
        summary["evaluation"] = str(out_dir / "evaluation.json")

        def human() -> None:
            from rich.table import Table

            refs = doc["dataset"]["references"]
            table = Table(title=f"{doc['dataset']['pairs']} {split} pairs, unknown cells "
                          f"(reference: {refs['truth']} truth, {refs['target']} target)")
            table.add_column("variant", no_wrap=True)
            for k in METRIC_KEYS:
                table.add_column(HEADERS[k], justify="right", no_wrap=True)
            table.add_column("goal hit", justify="right", no_wrap=True)
            table.add_column("goal hit (prob.)", justify="right", no_wrap=True)
            for v, agg in doc["aggregate"].items():
                cells = ["-" if agg[k] is None else f"{agg[k]:.3f}" for k in METRIC_KEYS]
                hits = ["-" if agg[k] is None else f"{agg[k]:.3f}" for k in ("goal_hit_rate", "goal_hit_rate_prob")]
                table.add_row(v, *cells, *hits)
            console.print(table)
            trials = max((a["goal_trials"] for a in doc["aggregate"].values()), default=0)
            console.print(f"PSNR in dB on the unknown cells the reference knows (PSNR map: the whole map); acc +out: accuracy on "
                          f"every unknown cell, outside the house included; bF1 tolerance "
                          f"{doc['boundary_tolerance_cells']} cells; goal hit: the best cluster of the map (prob.: the "
                          f"most likely place) within 1 m of a hidden goal ({trials} goal(s) hidden from the input).")
            by_goal = _goal_table(doc["aggregate"])
            if by_goal is not None:
                console.print("goal hit rate per hidden goal category (trials):")
                console.print(by_goal)
            for w in doc.get("warnings", []):
                console.print(f"[yellow]warning:[/] {w}")
            rate = doc["timing"]["pairs_per_s"]
            console.print(f"{rate:.2f} pairs/s" if rate else "all pairs were already scored (resumed)")
            console.print(f"wrote {out_dir / 'evaluation.json'}" + (f" and {doc['grid']}" if doc.get("grid") else ""))

        emit(summary, json_output, human)


def _goal_table(aggregate: dict):
    """Goal hit rate per hidden goal category and variant (prob.: from probabilities), or None.
    Left out: variants that never guess (every rate 0, no probabilities), and the posterior mode's
    probability hits, which are the sample's (one belief)."""
    from rich.table import Table

    from plmd_cli.report.evaluate import MODE

    per = {v: agg.get("goal_hits_by_category") or {} for v, agg in aggregate.items()}
    columns = []  # (header, variant, rate key)
    for v, goals in per.items():
        for key, suffix in (("goal_hit_rate", ""), ("goal_hit_rate_prob", " prob.")):
            rates = [g[key] for g in goals.values() if key in g]
            if rates and (any(rates) or key == "goal_hit_rate_prob") and not (v == MODE and suffix):
                columns.append((v + suffix, v, key))
    names = sorted({g for goals in per.values() for g in goals})
    if not columns or not names:
        return None
    table = Table()
    table.add_column("goal (trials)", no_wrap=True)
    for header, _, _ in columns:
        table.add_column(header, justify="right", no_wrap=True)
    for name in names:
        trials = max(goals.get(name, {}).get("trials", 0) for goals in per.values())
        rates = [per[v].get(name, {}).get(key) for _, v, key in columns]
        table.add_row(f"{name} ({trials})", *("-" if r is None else f"{r:.2f}" for r in rates))
    return table
