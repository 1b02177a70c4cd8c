"""`plmd train`: two-stage PLMD training into a checkpoint folder (DDP under torchrun).

Option defaults come from plmd_cli.diffusion.config (TrainConfig and its ModelConfig), the one
place each setting is declared; this module only maps flags and a --config file onto them.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit, progress
from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.config import TrainConfig

D = TrainConfig.flat_defaults()


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_cmd(
        ctx: typer.Context,
        data: Annotated[Optional[Path], typer.Option("--data", help="Dataset folder (from `plmd collect`).")] = None,
        out: Annotated[Optional[Path], typer.Option("--out", help="Checkpoint folder to write (and resume from).")] = None,
        config: Annotated[Optional[Path], typer.Option("--config", help="TOML file of training settings (option names with _ for -, top level or a [train] table); flags given on the command line win.")] = None,
        variant: Annotated[str, typer.Option(help="plmd | ir-sde | no-obstacle | strdiffusion | oneshot (the learned one-step baseline).")] = D["variant"],
        stage: Annotated[str, typer.Option(help="obstacle | semantic | all (obstacle first, then semantic).")] = D["stage"],
        steps: Annotated[int, typer.Option(help="Optimisation steps per stage.")] = D["steps"],
        batch_size: Annotated[int, typer.Option("--batch-size", help="Global batch size (split over DDP ranks).")] = D["batch_size"],
        resolution: Annotated[int, typer.Option(help="Training resolution in pixels; 0 = the dataset's.")] = D["resolution"],
        arch: Annotated[str, typer.Option(help="Network size: tiny | small | medium | paper | deep (bottleneck sees the whole map).")] = D["arch"],
        head: Annotated[str, typer.Option(help="Network output: image (a colour x0 estimate) | categorical (class logits, trained with cross-entropy too).")] = D["head"],
        ce_weight: Annotated[float, typer.Option("--ce-weight", help="Categorical head: weight of the cross-entropy on unknown cells.")] = D["ce_weight"],
        t_sampling: Annotated[str, typer.Option("--t-sampling", help="Training t: uniform | late (density rising towards T, the no-signal end) | late-end (late, plus --end-share of each batch at t = T).")] = D["t_sampling"],
        end_share: Annotated[float, typer.Option("--end-share", help="late-end: the share of each batch drawn at t = T.")] = D["end_share"],
        precision: Annotated[str, typer.Option(help="auto (bf16 where the hardware has it) | fp32 | bf16.")] = D["precision"],
        fusion: Annotated[str, typer.Option(help="Obstacle fusion of the semantic net: spade | cnn | attention.")] = D["fusion"],
        T: Annotated[int, typer.Option("--T", help="Diffusion steps of the SDE.")] = D["T"],
        self_condition: Annotated[bool, typer.Option("--self-condition", help="Each reverse step also sees the net's x0 estimate from the step before (self-conditioning).")] = D["self_condition"],
        init_from: Annotated[Optional[Path], typer.Option("--init-from", help="Start a new run from this checkpoint's weights (fine-tuning); with --self-condition its new inputs start at zero.")] = None,
        default_steps: Annotated[int, typer.Option("--default-steps", help="Reverse steps completions take when none are given (0 = T).")] = D["default_steps"],
        schedule: Annotated[str, typer.Option(help="Theta schedule: cosine | linear | constant.")] = D["schedule"],
        prediction: Annotated[str, typer.Option(help="UNet output: x0 (preconditioned, default) | noise (raw IR-SDE).")] = D["prediction"],
        loss_weight: Annotated[str, typer.Option("--loss-weight", help="Per-t loss weights: x0 (default) | uniform (IR-SDE).")] = D["loss_weight"],
        loss: Annotated[str, typer.Option("--loss", help="Distance of the loss: l2 (default, the posterior mean) | l1 (IR-SDE).")] = D["loss"],
        lr: Annotated[float, typer.Option(help="Adam learning rate.")] = D["lr"],
        lr_decay: Annotated[str, typer.Option("--lr-decay", help="Learning rate over each stage: constant | cosine (from --lr down to 0 at the last of --steps; a run resumed with the same --steps stays on the curve).")] = D["lr_decay"],
        ema_decay: Annotated[float, typer.Option("--ema-decay", help="EMA decay of the saved weights.")] = D["ema_decay"],
        guide_state: Annotated[str, typer.Option("--guide-state", help="How stage 2 gets c_{tau-1}: model | marginal.")] = D["guide_state"],
        supervision: Annotated[str, typer.Option(help="What unknown cells learn to become: target (the map at step F, as the paper) | truth (the scene's true layout, where the dataset has it).")] = D["supervision"],
        device: Annotated[str, typer.Option(help="auto | cpu | cuda | cuda:N.")] = D["device"],
        ckpt_every: Annotated[int, typer.Option("--ckpt-every", help="Checkpoint every N steps.")] = D["ckpt_every"],
        val_every: Annotated[int, typer.Option("--val-every", help="Validate every N steps.")] = D["val_every"],
        val_steps: Annotated[int, typer.Option("--val-steps", help="Sampling steps for the validation PSNR.")] = D["val_steps"],
        val_pairs: Annotated[int, typer.Option("--val-pairs", help="Val pairs scored at each validation, spread evenly over the split.")] = D["val_pairs"],
        no_augment: Annotated[bool, typer.Option("--no-augment", help="Disable flip/rot90 augmentation.")] = not D["augment"],
        resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out exactly where it stopped.")] = D["resume"],
        seed: SeedOpt = D["seed"],
        json_output: JsonOpt = False,
    ) -> None:
        """Train the obstacle network, then the obstacle-conditioned semantic network."""
        flags = {k: v for k, v in ctx.params.items() if k in D}
        flags.update(augment=not no_augment)
        if config is not None:
            from plmd_cli.core.config import read_toml_settings

            given = {k for k in ctx.params if (src := ctx.get_parameter_source(k)) is not None and src.name == "COMMANDLINE"}
            if "no_augment" in given:
                given.add("augment")
            from_file = read_toml_settings(config, "train", {"data": "", "out": "", **D})
            flags.update({k: v for k, v in from_file.items() if k not in given})
        flags["data"] = flags.get("data") or data
        flags["out"] = flags.get("out") or out
        if flags["data"] is None or flags["out"] is None:
            raise PlmdError("give --data and --out (on the command line or in the --config file).")
        flags["data"], flags["out"] = str(flags["data"]), str(flags["out"])
        flags["init_from"] = str(flags.get("init_from") or "")
        cfg = TrainConfig.from_flat(**flags).validate()
        n_stages = len(cfg.stages())
        from plmd_cli.diffusion.train import train

        seen: dict = {"val": None, "stage": None, "at": 0}
        # Under torchrun only rank 0 reports; the other ranks train silently.
        rank0 = int(os.environ.get("RANK", "0")) == 0
        if rank0:
            console.print(_arithmetic_line(cfg))
        with progress("training", n_stages * cfg.steps, disable=not rank0) as advance:

            def on_progress(st: str, done: int, total: int, status: dict) -> None:
                if st == "cache":
                    if done == total or done % 200 == 0:
                        advance(0, status=f"decoding pairs into the dataset cache {done}/{total}")
                    return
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

        result = {"checkpoint": cfg.out, "variant": cfg.model.variant, "stages": {
            k: {kk: v.get(kk) for kk in ("steps_done", "done", "final_loss", "seconds")} | (
                {"last_val": v["history"][-1]} if v.get("history") else {})
            for k, v in summary["stages"].items()}}

        def human() -> None:
            for k, v in result["stages"].items():
                console.print(f"{k}: {v['steps_done']} steps, loss {v['final_loss']}, {v['seconds']} s"
                              + (f", val {v['last_val']}" if "last_val" in v else ""))
            console.print(f"checkpoint written to {cfg.out}")

        if rank0:
            emit(result, json_output, human)


def _arithmetic_line(cfg: TrainConfig) -> str:
    """Where and in which precision the run computes. A CPU without native bf16 falls back to fp32
    silently otherwise, and a step there takes ~4x as long (README, Benchmarks)."""
    from plmd_cli.diffusion.device import autocast_dtype, precision_name, resolve_device

    device = resolve_device(cfg.device)
    name = precision_name(autocast_dtype(cfg.precision, device))
    slow = device.type == "cpu" and name == "fp32" and cfg.precision == "auto"
    return f"training on {device} in {name}" + (
        " (this CPU has no native bf16: a step takes ~4x as long as in bf16 on a CPU with AMX)" if slow else "")
