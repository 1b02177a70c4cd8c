"""`plmd train`: two-stage PLMD training into a checkpoint folder (DDP under torchrun)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.core.errors import PlmdError


# CLI parameter -> TrainConfig field, where the names differ.
_PARAM_OF_FIELD = {"augment": "no_augment"}


def _from_toml(path: Path, ctx: typer.Context, config_cls) -> dict:
    """Settings from a TOML file (top level or a [train] table), minus flags given explicitly."""
    import tomllib
    from dataclasses import fields

    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise PlmdError(f"--config {path} does not exist.") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"--config {path} is not valid TOML ({e}).") from None
    doc = doc.get("train", doc)
    known = {f.name for f in fields(config_cls)}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise PlmdError(f"--config {path}: unknown setting(s) {', '.join(unknown)}; use TrainConfig field names.")
    defaults = {f.name: f.default for f in fields(config_cls)}
    out = {}
    for key, value in doc.items():
        want = type(defaults[key]) if key in defaults and not isinstance(defaults[key], type(fields)) else None
        if want in (int, float, str, bool, tuple):
            ok = isinstance(value, list) if want is tuple else (
                isinstance(value, (int, float)) and not isinstance(value, bool) if want is float else
                isinstance(value, want) and (want is bool or not isinstance(value, bool)))
            if not ok:
                raise PlmdError(f"--config {path}: '{key}' must be a {want.__name__}, got {value!r}.")
        param = _PARAM_OF_FIELD.get(key, key)
        source = ctx.get_parameter_source(param)
        if source is not None and source.name == "COMMANDLINE":
            continue
        out[key] = value
    return out


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_cmd(
        ctx: typer.Context,
        data: Annotated[Optional[Path], typer.Option("--data", help="Dataset folder (from `plmd collect`).")] = None,
        out: Annotated[Optional[Path], typer.Option("--out", help="Checkpoint folder to write (and resume from).")] = None,
        config: Annotated[Optional[Path], typer.Option("--config", help="TOML file of training settings (TrainConfig field names); flags given on the command line win.")] = None,
        variant: Annotated[str, typer.Option(help="plmd | ir-sde | no-obstacle | strdiffusion.")] = "plmd",
        stage: Annotated[str, typer.Option(help="obstacle | semantic | all (obstacle first, then semantic).")] = "all",
        steps: Annotated[int, typer.Option(help="Optimisation steps per stage.")] = 2000,
        batch_size: Annotated[int, typer.Option("--batch-size", help="Global batch size (split over DDP ranks).")] = 8,
        resolution: Annotated[int, typer.Option(help="Training resolution in pixels; 0 = the dataset's.")] = 0,
        arch: Annotated[str, typer.Option(help="Network size: tiny | small | medium | paper.")] = "small",
        fusion: Annotated[str, typer.Option(help="Obstacle fusion of the semantic net: spade | cnn | attention.")] = "spade",
        T: Annotated[int, typer.Option("--T", help="Diffusion steps of the SDE.")] = 100,
        schedule: Annotated[str, typer.Option(help="Theta schedule: cosine | linear | constant.")] = "cosine",
        prediction: Annotated[str, typer.Option(help="UNet output: x0 (preconditioned, default) | noise (raw IR-SDE).")] = "x0",
        loss_weight: Annotated[str, typer.Option("--loss-weight", help="Per-t loss weights: x0 (default) | uniform (IR-SDE).")] = "x0",
        loss: Annotated[str, typer.Option("--loss", help="Distance of the loss: l2 (default, the posterior mean) | l1 (IR-SDE).")] = "l2",
        lr: Annotated[float, typer.Option(help="Adam learning rate.")] = 1e-4,
        ema_decay: Annotated[float, typer.Option("--ema-decay", help="EMA decay of the saved weights.")] = 0.999,
        guide_state: Annotated[str, typer.Option("--guide-state", help="How stage 2 gets c_{tau-1}: model | marginal.")] = "model",
        supervision: Annotated[str, typer.Option(help="What unknown cells learn to become: target (the map at step F, as the paper) | truth (the scene's true layout, where the dataset has it).")] = "target",
        device: Annotated[str, typer.Option(help="auto | cpu | cuda | cuda:N.")] = "auto",
        ckpt_every: Annotated[int, typer.Option("--ckpt-every", help="Checkpoint every N steps.")] = 500,
        val_every: Annotated[int, typer.Option("--val-every", help="Validate every N steps.")] = 500,
        val_steps: Annotated[int, typer.Option("--val-steps", help="Sampling steps for the validation PSNR.")] = 25,
        no_augment: Annotated[bool, typer.Option("--no-augment", help="Disable flip/rot90 augmentation.")] = False,
        resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out exactly where it stopped.")] = False,
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Train the obstacle network, then the obstacle-conditioned semantic network."""
        from plmd_cli.diffusion.train import TrainConfig, train

        settings = dict(
            data=data, out=out, variant=variant, stage=stage, steps=steps, batch_size=batch_size,
            resolution=resolution, arch=arch, fusion=fusion, T=T, schedule=schedule, prediction=prediction,
            loss_weight=loss_weight, loss=loss, lr=lr, ema_decay=ema_decay,
            guide_state=guide_state, supervision=supervision, device=device, ckpt_every=ckpt_every, val_every=val_every,
            val_steps=val_steps, augment=not no_augment, resume=resume, seed=seed,
        )
        if config is not None:
            settings.update(_from_toml(config, ctx, TrainConfig))
        if settings["data"] is None or settings["out"] is None:
            raise PlmdError("give --data and --out (on the command line or in the --config file).")
        settings["data"], settings["out"] = str(settings["data"]), str(settings["out"])
        if "betas" in settings:
            settings["betas"] = tuple(settings["betas"])
        cfg = TrainConfig(**settings)
        variant, stage, steps, out = cfg.variant, cfg.stage, cfg.steps, Path(cfg.out)
        from plmd_cli.diffusion.model import VARIANTS

        n_stages = 2 if stage == "all" and variant in VARIANTS and VARIANTS[variant].guide else 1
        seen: dict = {"val": None, "stage": None, "at": 0}

        # Under torchrun only rank 0 reports; the other ranks train silently.
        rank0 = int(os.environ.get("RANK", "0")) == 0
        with progress("training", n_stages * steps, disable=not rank0) as advance:

            def on_progress(st: str, done: int, total: int, status: dict) -> None:
                if "val_psnr" in status:
                    seen["val"] = status
                text = f"{st} loss {status['loss']:.4f}"
                if seen["val"]:
                    text += f" | val loss {seen['val']['val_loss']:.4f} psnr {seen['val']['val_psnr']:.2f} dB"
                if seen["stage"] != st:  # a new stage, or a resumed one: jump to its position
                    seen["stage"], seen["at"] = st, 0
                advance(done - seen["at"], status=text)
                seen["at"] = done

            summary = train(cfg, on_progress)

        result = {"checkpoint": str(out), "variant": variant, "stages": {
            k: {kk: v.get(kk) for kk in ("steps_done", "done", "final_loss", "seconds")} | (
                {"last_val": v["history"][-1]} if v.get("history") else {})
            for k, v in summary["stages"].items()}}

        def human() -> None:
            for k, v in result["stages"].items():
                console.print(f"{k}: {v['steps_done']} steps, loss {v['final_loss']}, {v['seconds']} s"
                              + (f", val {v['last_val']}" if "last_val" in v else ""))
            console.print(f"checkpoint written to {out}")

        if rank0:
            emit(result, json_output, human)
