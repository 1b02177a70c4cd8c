"""Checkpoint folders: config.json + model.safetensors (EMA weights) + train_state.pt (resume).

config.json is written last and records the sha256 of the other two files, so a folder whose
writing was interrupted (or whose files were swapped or damaged) fails loading with one clear
PlmdError instead of being half-trusted.

The only module that reads checkpoint folders. Reading a folder's config (read_checkpoint_config,
checkpoint_identity) needs no torch, so reports can describe checkpoints cheaply; torch and
safetensors are imported where weights are touched.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

from typing import TYPE_CHECKING

from plmd_cli import __version__
from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_bytes, atomic_write_json, sha256_bytes, sha256_file
from plmd_cli.diffusion.config import LEGACY_MODEL_FIELDS, ModelConfig
from plmd_cli.labelmap import Palette, load_palette, load_recorded_palette

if TYPE_CHECKING:
    import torch

    from plmd_cli.diffusion.model import PlmdModel

CHECKPOINT_FORMAT = "plmd-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
CONFIG = "config.json"
WEIGHTS = "model.safetensors"
TRAIN_STATE = "train_state.pt"


def model_state(model: PlmdModel) -> dict[str, torch.Tensor]:
    state = {f"main.{k}": v for k, v in model.main_net.state_dict().items()}
    if model.guide_net is not None:
        state.update({f"guide.{k}": v for k, v in model.guide_net.state_dict().items()})
    return {k: v.detach().cpu().contiguous() for k, v in state.items()}


def save_checkpoint(
    out: str | os.PathLike,
    model: PlmdModel,
    training: dict,
    train_state: dict | None = None,
) -> Path:
    """Write the folder; `model` should carry the EMA weights."""
    import torch
    from safetensors.torch import save as st_save

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    weights = st_save(model_state(model), metadata={"format": CHECKPOINT_FORMAT})
    atomic_write_bytes(out / WEIGHTS, weights)
    files = {WEIGHTS: sha256_bytes(weights)}
    if train_state is not None:
        buf = io.BytesIO()
        torch.save(train_state, buf)
        atomic_write_bytes(out / TRAIN_STATE, buf.getvalue())
        files[TRAIN_STATE] = sha256_bytes(buf.getvalue())
    cfg = model.cfg
    atomic_write_json(out / CONFIG, {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "plmd_version": __version__,
        "variant": cfg.variant,
        "model": cfg.to_dict(),
        "architecture": {
            "main": cfg.main_net_config(model.palette.n).to_dict(),
            "guide": cfg.guide_net_config(model.palette.n).to_dict() if cfg.spec.guide else None,
        },
        "sde": model.sde.config(),
        "palette": model.palette.name,
        "palette_sha256": model.palette.sha256,
        "resolution": cfg.resolution,
        "training": training,
        "files": files,
    })
    atomic_write_bytes(out / "MODEL_CARD.md", model_card(model, training).encode())
    return out


def model_card(model: PlmdModel, training: dict) -> str:
    """A human summary next to the weights (regenerated with every checkpoint)."""
    cfg = model.cfg
    n_main = sum(p.numel() for p in model.main_net.parameters())
    n_guide = sum(p.numel() for p in model.guide_net.parameters()) if model.guide_net is not None else 0
    lines = [
        f"# plmd checkpoint: {cfg.variant} / {cfg.arch}",
        "",
        f"- plmd {__version__}, checkpoint format {CHECKPOINT_FORMAT_VERSION}",
        f"- variant `{cfg.variant}`: main chain `{cfg.spec.main}`, guide chain `{cfg.spec.guide}`"
        + (f", fusion `{cfg.fusion}`" if cfg.spec.guide else ""),
        f"- architecture `{cfg.arch}`: {n_main:,} main + {n_guide:,} guide parameters; prediction `{cfg.prediction}`",
        f"- SDE: T = {cfg.T}, lambda = {cfg.max_sigma:.4f}, schedule `{cfg.schedule}`, eps = {cfg.eps}",
        f"- palette `{model.palette.name}` (sha256 {model.palette.sha256[:12]}...), resolution {cfg.resolution} px",
        f"- dataset: {training.get('dataset', 'unknown')} {training.get('dataset_pairs', '')}",
    ]
    tc = training.get("train_config")
    if tc:
        lines.append(f"- objective: loss `{tc.get('loss', 'l1')}`, weights `{tc.get('loss_weight')}`, head `{cfg.head}`"
                     f" (cross-entropy weight {tc.get('ce_weight', 0)}), t sampling `{tc.get('t_sampling', 'uniform')}`"
                     + (f" ({tc.get('end_share', 0.25)} of each batch at t = T)" if tc.get("t_sampling") == "late-end" else "")
                     + ", "
                     f"supervision `{tc.get('supervision')}`, lr {tc.get('lr')}"
                     + (f" ({tc['lr_decay']} decay to 0)" if tc.get("lr_decay", "constant") != "constant" else "")
                     + f", batch {tc.get('batch_size')}, "
                     f"seed {tc.get('seed')}, precision {training.get('precision', 'fp32')}")
    lines += [
        "",
        "## Training",
        "",
    ]
    for stage, info in training.get("stages", {}).items():
        last = info.get("history", [{}])[-1] if info.get("history") else {}
        lines.append(f"- {stage}: {info.get('steps_done', 0)} steps, done = {info.get('done')}, "
                     f"final loss {info.get('final_loss')}, last validation {last or 'none'}")
    src = training.get("init_from")
    for stage, steps in (src or {}).get("steps", {}).items():
        if stage not in training.get("stages", {}):
            lines.append(f"- {stage}: inherited from {src['checkpoint']} ({steps} steps), not trained in this run")
    if not training.get("stages") and not src:
        lines.append("- untrained")
    lines += ["", "## Use", "",
              "```python",
              "from plmd_cli.diffusion.complete import Completer",
              "completer = Completer.load(\"<this folder>\")",
              "lp = completer.complete_tensor(map_tensor)   # (n+4, H, W) -> L^P (n+2, H, W)",
              "```", "",
              "Completions are hypotheses for unknown cells only; observed cells are returned unchanged. "
              "The model knows only the layouts of its training data.", ""]
    return "\n".join(lines)


def training_budget(cfg: dict) -> tuple[dict[str, int], float]:
    """The steps behind each network of a checkpoint and the seconds they took: this run's plus,
    for a run started from another checkpoint's weights (--init-from), everything behind those."""
    training = cfg.get("training", {})
    src = training.get("init_from", {})
    steps, seconds = dict(src.get("steps", {})), float(src.get("seconds") or 0.0)
    for stage, info in training.get("stages", {}).items():
        steps[stage] = steps.get(stage, 0) + int(info.get("steps_done", 0))
        seconds += float(info.get("seconds") or 0.0)
    return steps, seconds


def stage_trained(training: dict, stage: str) -> bool:
    """Whether a network ("obstacle" / "semantic") finished training, given a checkpoint's
    `training` record: in this run, or, for a run that started from another checkpoint's weights
    (--init-from) and did not train it, in that one (a fine-tune of one network keeps the source's
    other network, which counts as trained through init_from's steps)."""
    own = training.get("stages", {}).get(stage)
    if own is not None:
        return bool(own.get("done"))
    return training.get("init_from", {}).get("steps", {}).get(stage, 0) > 0


def semantic_trained(cfg: dict) -> bool:
    """stage_trained of a checkpoint's semantic network (cfg: its config.json)."""
    return stage_trained(cfg.get("training", {}), "semantic")


def read_checkpoint_config(path: str | os.PathLike) -> dict:
    path = Path(path)
    cfg_path = path / CONFIG
    if not path.is_dir():
        raise PlmdError(f"{path} is not a checkpoint folder; pass the folder `plmd train --out` wrote.")
    if not cfg_path.is_file():
        raise PlmdError(f"{path} has no {CONFIG}; it is not a (complete) plmd checkpoint folder.")
    try:
        cfg = json.loads(cfg_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise PlmdError(f"{cfg_path} is not valid JSON ({e}); the checkpoint is damaged, retrain or re-download it.") from None
    if cfg.get("format") != CHECKPOINT_FORMAT:
        raise PlmdError(f"{cfg_path} is not a plmd checkpoint config (format {cfg.get('format')!r}).")
    if cfg.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise PlmdError(
            f"{cfg_path} has checkpoint format version {cfg.get('format_version')}; this plmd reads "
            f"version {CHECKPOINT_FORMAT_VERSION}, so upgrade plmd or retrain."
        )
    return cfg


def checkpoint_identity(path: str | os.PathLike) -> dict:
    """What a run record needs to name a checkpoint: path, weights sha256 and model settings."""
    cfg = read_checkpoint_config(path)
    return {"checkpoint": str(path), "checkpoint_sha256": cfg.get("files", {}).get(WEIGHTS),
            "model": {**LEGACY_MODEL_FIELDS, **cfg.get("model", {})}, "precision": cfg.get("training", {}).get("precision")}


def _check_file(path: Path, cfg: dict, name: str) -> None:
    want = cfg.get("files", {}).get(name)
    if not (path / name).is_file():
        raise PlmdError(f"{path} lacks {name}; the checkpoint is incomplete, retrain or re-download it.")
    if want and sha256_file(path / name) != want:
        raise PlmdError(f"{path / name} does not match the checksum in {CONFIG}; the file is damaged or from another run.")


def check_palette(cfg: dict, path: Path, palette: str | Palette | None = None) -> Palette:
    """The checkpoint's palette, verified by content hash (and against `palette` if given)."""
    pal = load_recorded_palette(cfg.get("palette", ""), cfg.get("palette_sha256"), str(path))
    if palette is not None:
        want = load_palette(palette)
        if want.sha256 != pal.sha256:
            raise PlmdError(
                f"{path} was trained with palette '{pal.name}' but the input uses '{want.name}'; "
                "convert the map with `plmd maps convert` or use a checkpoint trained on that palette."
            )
    return pal


def load_checkpoint(path: str | os.PathLike, device: str | torch.device = "cpu", palette=None) -> tuple[PlmdModel, dict]:
    """(model with the EMA weights, in eval mode, config dict); every problem is a PlmdError."""
    from plmd_cli.diffusion.model import PlmdModel

    path = Path(path)
    cfg = read_checkpoint_config(path)
    model = PlmdModel(model_config_of(cfg, path), check_palette(cfg, path, palette))
    load_model_state(model, read_weights(path, cfg), path / WEIGHTS)
    return model.to(device).eval(), cfg


def model_config_of(cfg: dict, path: Path) -> ModelConfig:
    try:
        return ModelConfig(**{**LEGACY_MODEL_FIELDS, **cfg["model"]})
    except (KeyError, TypeError) as e:
        raise PlmdError(f"{path / CONFIG} has an invalid model section ({e}); retrain with this plmd version.") from None


def read_weights(path: str | os.PathLike, cfg: dict) -> dict[str, torch.Tensor]:
    """model.safetensors, checked against config.json's checksum: {"main.<param>" | "guide.<param>": tensor}."""
    from safetensors import SafetensorError
    from safetensors.torch import load as st_load

    path = Path(path)
    _check_file(path, cfg, WEIGHTS)
    try:
        return st_load((path / WEIGHTS).read_bytes())
    except (SafetensorError, OSError, ValueError) as e:
        raise PlmdError(f"{path / WEIGHTS} is not a readable safetensors file ({e}).") from None


def load_model_state(model: PlmdModel, state: dict[str, torch.Tensor], where, nets: tuple[str, ...] = ("main", "guide")) -> None:
    """Load `state` (as read_weights returns it) into the model's `nets` ("main" and/or "guide")."""
    for prefix in nets:
        net = model.main_net if prefix == "main" else model.guide_net
        part = {k[len(prefix) + 1 :]: v for k, v in state.items() if k.startswith(prefix + ".")}
        if net is None:
            if part:
                raise PlmdError(f"{where} holds {prefix} weights that the configured variant does not use.")
            continue
        try:
            net.load_state_dict(part, strict=True)
        except RuntimeError as e:
            first = str(e).strip().splitlines()[0][:200]
            raise PlmdError(f"{where}: the weights do not fit the configured architecture ({first}).") from None


def load_train_state(path: str | os.PathLike, cfg: dict) -> dict:
    import torch

    path = Path(path)
    _check_file(path, cfg, TRAIN_STATE)
    try:
        return torch.load(path / TRAIN_STATE, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a damaged file
        raise PlmdError(f"{path / TRAIN_STATE} cannot be read ({type(e).__name__}); resume is impossible, retrain.") from None
