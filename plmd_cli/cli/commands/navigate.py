"""`plmd navigate`: ObjectNav / Instance-ImageNav / Multi-Robot ObjectNav episodes with a strategy,
optionally assisted by PLMD; per-episode records, resumable, in the paper's table layout."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from typer.core import TyperCommand

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.nav.plugin_options import DEFAULT_BELIEF, DEFAULT_GOAL

DEFAULT_CHECKPOINT = ":default:"  # what a bare `--plmd` stands for: the shipped checkpoint


class NavigateCommand(TyperCommand):
    """`--plmd` takes an optional value: a bare `--plmd` means the default checkpoint."""

    def parse_args(self, ctx, args):
        out = []
        for i, a in enumerate(args):
            out.append(a)
            if a == "--plmd" and (i + 1 == len(args) or args[i + 1].startswith("-")):
                out.append(DEFAULT_CHECKPOINT)
        return super().parse_args(ctx, out)


def _pair(text: str, what: str, sep: str, cast=int) -> tuple:
    from plmd_cli.core.errors import PlmdError

    parts = text.split(sep)
    try:
        if len(parts) != 2:
            raise ValueError
        return cast(parts[0]), cast(parts[1])
    except ValueError:
        raise PlmdError(f"{what} must look like A{sep}B (got {text!r}).") from None


def _houses(text: str) -> tuple[int, ...]:
    from plmd_cli.core.errors import PlmdError

    out: list[int] = []
    try:
        for part in text.split(","):
            a, _, b = part.partition("-")
            out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    except ValueError:
        raise PlmdError(f"--houses must list house seeds like 5000-5019 or 5000,5003 (got {text!r}).") from None
    return tuple(out)


def _table(result: dict) -> None:
    from rich.table import Table

    s = result["summary"]
    method = result["strategy"] + (" + PLMD" if result["plmd"] else "")
    skipped = result.get("skipped") or []
    note = f", {len(skipped)} skipped" if skipped else ""
    t = Table(title=f"{result['task'].upper()} on {result['scene_set']} ({s['episodes']} episodes{note})", title_justify="left")
    for col in ("Method", "SR", "SPL", "SoftSPL", "DTG (m)", "steps", "s / episode", "PLMD share"):
        t.add_column(col, justify="left" if col == "Method" else "right", no_wrap=True)

    def f(v, fmt="{:.3f}"):
        return "-" if v is None else fmt.format(v)

    t.add_row(method, f(s["success"]), f(s["spl"]), f(s["soft_spl"]), f(s["distance_to_goal"], "{:.2f}"),
              f(s["steps"], "{:.0f}"), f(s["wall_s"], "{:.1f}"),
              f(s["plmd_share"], "{:.0%}") if result["plmd"] else "-")
    console.print(t)
    for item in skipped[:10]:
        console.print(f"skipped: {item['reason']}")
    if len(skipped) > 10:
        console.print(f"... and {len(skipped) - 10} more (skipped.jsonl)")
    console.print(f"records: {result['out']}/episodes.jsonl" + (f" ({result['resumed']} resumed)" if result["resumed"] else ""))


def register(app: typer.Typer) -> None:
    @app.command("navigate", cls=NavigateCommand)
    def navigate_cmd(
        task: Annotated[str, typer.Option("--task", help="on (ObjectNav), iin (Instance-ImageNav) or mron (multi-robot ObjectNav).")] = "on",
        strategy: Annotated[str, typer.Option("--strategy", help="fbe, prior, mcoconav (MRON), iin (IIN) or oracle-map; --list says what each is.")] = "fbe",
        plmd: Annotated[Optional[str], typer.Option("--plmd", metavar="[CKPT]", help="Assist the strategy with PLMD; a bare --plmd uses the shipped checkpoint.")] = None,
        episodes: Annotated[Optional[Path], typer.Option("--episodes", help="habitat episode file (.json.gz) to run; default: generate on held-out houses.")] = None,
        num_episodes: Annotated[Optional[int], typer.Option("--num-episodes", help="Episodes to generate (default 50), or the first N of --episodes.")] = None,
        scene_dir: Annotated[Optional[Path], typer.Option("--scene-dir", help="Folder of the episodes' scene files (or of scenes to generate episodes on).")] = None,
        episode_set: Annotated[str, typer.Option("--episode-set", help="Generated episodes: small (houses 5000-5019, goals 1-30 m) or large (houses 6000-6039 of 150-400 m2, goals 10-40 m, never in the start room).")] = "small",
        houses: Annotated[Optional[str], typer.Option("--houses", help="Procedural house seeds to generate episodes on (default: the episode set's; never the training seeds 0-419).")] = None,
        robots: Annotated[int, typer.Option("--robots", help="MRON: robots per episode.")] = 2,
        out: Annotated[Optional[Path], typer.Option("--out", help="Run folder (resumed if it holds a partial run); default runs/nav-TASK-STRATEGY[-plmd].")] = None,
        workers: Annotated[int, typer.Option("--workers", help="Worker processes (records do not depend on it).")] = 1,
        shard_text: Annotated[Optional[str], typer.Option("--shard", help="I/N: run every N-th episode from I (job arrays), into OUT/shard-I-of-N.")] = None,
        video: Annotated[bool, typer.Option("--video", help="Write PNG frames and a GIF of the paper-style picture.")] = False,
        video_episodes: Annotated[Optional[str], typer.Option("--video-episodes", help="Comma-separated episode ids to film (default: the first).")] = None,
        max_steps: Annotated[int, typer.Option("--max-steps", help="Step budget per robot.")] = 500,
        success_distance: Annotated[float, typer.Option("--success-distance", help="Metres to the nearest goal view point (all within 1 m of the goal, in view) that count as success; paper ON: 0.2.")] = 0.2,
        semantics: Annotated[str, typer.Option("--semantics", help="noisy (segmentation stand-in) or gt.")] = "noisy",
        iin_explorer: Annotated[str, typer.Option("--iin-explorer", help="iin: explore with fbe or prior.")] = "fbe",
        diffuse: Annotated[Optional[str], typer.Option("--diffuse", help="PLMD schedule START,EVERY in environment steps (default: 25,25 with the first-step belief, the paper's 100,50 with the chain).")] = None,
        diffuse_steps: Annotated[Optional[int], typer.Option("--diffuse-steps", help="PLMD sampling steps (default: the checkpoint's default steps; at most its T).")] = None,
        plmd_samples: Annotated[int, typer.Option("--plmd-samples", help="Completions per call (their per-cell vote and mean probabilities).")] = 1,
        plmd_goal: Annotated[str, typer.Option("--plmd-goal", help="How the belief steers: frontier (most goal probability per metre behind a frontier), blend (averaged with the strategy's frontier score) or candidate (the paper's: the likeliest place becomes a goal).")] = DEFAULT_GOAL,
        plmd_belief: Annotated[str, typer.Option("--plmd-belief", help="first-step (one call of each network: the goal probabilities and the most likely map) or chain (the full sampling chain).")] = DEFAULT_BELIEF,
        no_clustering: Annotated[bool, typer.Option("--no-clustering", help="Ablation: every probable goal pixel is a goal (no choice of the likeliest place).")] = False,
        image_replacement: Annotated[bool, typer.Option("--image-replacement", help="Ablation: the strategy reads the completed map wherever its own is unknown.")] = False,
        weights: Annotated[str, typer.Option("--weights", help="Cluster weights DENSITY,SIZE,DISTANCE.")] = "0.5,0.4,0.1",
        device: Annotated[str, typer.Option("--device", help="Device of the PLMD model (cpu, cuda, auto).")] = "cpu",
        skip_unservable: Annotated[bool, typer.Option("--skip-unservable/--refuse-unservable", help="Episodes the scenes cannot serve (no goal seen from navigable floor) are recorded as skipped and counted (default), or refuse the run.")] = True,
        episodes_only: Annotated[bool, typer.Option("--episodes-only", help="Write the generated episode file into OUT and stop.")] = False,
        list_strategies: Annotated[bool, typer.Option("--list", help="List the strategies (what each is and is not) and exit.")] = False,
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Navigate ObjectNav / Instance-ImageNav / multi-robot episodes with a strategy, with or without PLMD."""
        from plmd_cli.core.errors import PlmdError
        from plmd_cli.nav.config import AssistConfig, IinConfig, NavConfig
        from plmd_cli.nav.runner import RunSpec, navigate
        from plmd_cli.nav.strategies import check_strategy, describe

        if list_strategies:
            items = describe()

            def human_list() -> None:
                for s in items:
                    console.print(f"[bold]{s['name']}[/] ({'/'.join(t.upper() for t in s['tasks'])}): {s['summary']}\n"
                                  f"    not: {s['limits']}")

            emit({"strategies": items}, json_output, human_list)
            return
        config = NavConfig(task=task, strategy=strategy, max_steps=max_steps, success_distance_m=success_distance,
                           semantics=semantics, iin=IinConfig(explorer=iin_explorer))
        check_strategy(strategy, task)
        assist = None
        if plmd is not None:
            from plmd_cli.diffusion.config import default_checkpoint_dir
            from plmd_cli.localize import ClusterWeights

            ckpt = str(default_checkpoint_dir()) if plmd == DEFAULT_CHECKPOINT else plmd
            w = ClusterWeights.parse(weights)
            assist = AssistConfig(checkpoint=ckpt, goal=plmd_goal, belief=plmd_belief,
                                  diffuse=_pair(diffuse, "--diffuse", ",") if diffuse else None, steps=diffuse_steps,
                                  samples=plmd_samples, clustering=not no_clustering, image_replacement=image_replacement,
                                  weights=(w.density, w.size, w.distance), device=device)
            from plmd_cli.diffusion.checkpoint import read_checkpoint_config

            # a missing or broken checkpoint, or too many steps for it, fails now, not at step 100
            model = read_checkpoint_config(ckpt).get("model") or {}
            model_T = model.get("T")
            if assist.belief == "first-step" and model.get("head", "image") != "categorical" \
                    and model.get("variant") != "oneshot":
                raise PlmdError(f"{ckpt} has an image head, which gives no first-step belief; add --plmd-belief chain.")
            if diffuse_steps is not None and isinstance(model_T, int) and diffuse_steps > model_T:
                raise PlmdError(f"--diffuse-steps {diffuse_steps} exceeds the checkpoint's T = {model_T} ({ckpt}); "
                                f"use at most {model_T}.")
        elif no_clustering or image_replacement:
            raise PlmdError("--no-clustering and --image-replacement are PLMD ablations; add --plmd.")
        if episodes is not None and (houses is not None or episodes_only or episode_set != "small"):
            raise PlmdError("--houses, --episode-set and --episodes-only generate episodes; they do not go with "
                            "--episodes FILE.")
        gen = None
        if episodes is None:
            from plmd_cli.nav.generate import episode_set as named_set

            overrides = {"task": task, "num_episodes": num_episodes or 50, "seed": seed, "robots": robots}
            if scene_dir is not None:
                overrides |= {"houses": (), "scene_dir": str(scene_dir)}
            elif houses is not None:
                overrides["houses"] = _houses(houses)
            gen = named_set(episode_set, **overrides)
        run_shard = None
        if shard_text is not None:
            run_shard = _pair(shard_text, "--shard", "/")
        name = f"nav-{task}-{strategy}" + ("-plmd" if assist else "")
        spec = RunSpec(out=str(out or Path("runs") / name), config=config, assist=assist,
                       episodes_file=str(episodes) if episodes is not None else None, generate=gen,
                       scene_dir=str(scene_dir) if scene_dir is not None else None,
                       limit=num_episodes if episodes is not None else None, seed=seed, shard=run_shard,
                       video=tuple(v.strip() for v in video_episodes.split(",")) if video_episodes else (),
                       skip_unservable=skip_unservable)
        if episodes_only:
            from plmd_cli.nav.runner import episodes_for

            folder = spec.folder()
            folder.mkdir(parents=True, exist_ok=True)
            eps, path, scene_set = episodes_for(spec, folder, lambda d, n: progress(d, n, disable=json_output))
            result = {"episodes_file": str(path), "episodes": len(eps), "scene_set": scene_set}
            emit(result, json_output, lambda: console.print(f"[bold]{path}[/]: {len(eps)} {task.upper()} episodes on {scene_set}"))
            return
        if video and not spec.video:
            spec = _first_episode_video(spec)
        result = navigate(spec, workers=workers, progress=lambda d, n: progress(d, n, disable=json_output))
        emit(result, json_output, lambda: _table(result))


def _first_episode_video(spec):
    """--video without --video-episodes films the run's first episode (after sharding)."""
    from dataclasses import replace

    from plmd_cli.nav.episodes import shard
    from plmd_cli.nav.runner import episodes_for

    folder = spec.folder()
    folder.mkdir(parents=True, exist_ok=True)
    eps, _path, _set = episodes_for(spec, folder)
    eps = shard(eps, *spec.shard) if spec.shard else eps
    return replace(spec, video=(eps[0].episode_id,) if eps else ())
