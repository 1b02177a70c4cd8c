"""Where a training run starts: from scratch, from its own folder (--resume, or stage 2 on a
trained obstacle network), or from another checkpoint's weights (--init-from)."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.checkpoint import (
    TRAIN_STATE,
    check_palette,
    load_model_state,
    load_train_state,
    model_state,
    read_checkpoint_config,
    read_weights,
    training_budget,
)
from plmd_cli.diffusion.config import LEGACY_MODEL_FIELDS, TrainConfig
from plmd_cli.diffusion.model import PlmdModel


def net_of(model: PlmdModel, stage: str) -> nn.Module:
    return model.guide_net if stage == "obstacle" else model.main_net


def restore(out: Path, cfg: TrainConfig, model, ema_model, summary, stages, required: bool):
    """Load weights (and the resume state) of an earlier run into model / ema_model."""
    if not (out / "config.json").exists():
        if required:
            raise PlmdError(f"--resume: {out} holds no checkpoint to resume from; drop --resume to start fresh.")
        return summary, {}
    ck = read_checkpoint_config(out)
    recorded = {**LEGACY_MODEL_FIELDS, **ck["model"]}
    if recorded != model.cfg.to_dict():
        diff = sorted(k for k in recorded if recorded[k] != model.cfg.to_dict().get(k))
        raise PlmdError(f"{out} was trained with a different model configuration ({', '.join(diff)}); use another --out.")
    check_palette(ck, out, model.palette)
    state = read_weights(out, ck)
    old = ck.get("training", {}).get("stages", {})
    if not cfg.resume:
        # Stage 2 on its own: take the trained obstacle network, start the semantic one fresh.
        for m in (model, ema_model):
            load_model_state(m, state, out / "model.safetensors", nets=("guide",))
        if "obstacle" in old:
            summary["stages"]["obstacle"] = old["obstacle"]
        src = ck.get("training", {}).get("init_from")
        if src:  # what lies behind that obstacle network (src's seconds include its semantic stage's)
            summary["init_from"] = {**src, "steps": {"obstacle": src.get("steps", {}).get("obstacle", 0)}}
        return summary, {}
    load_model_state(model, state, out / "model.safetensors")
    load_model_state(ema_model, state, out / "model.safetensors")
    summary["stages"] = old
    if "init_from" in ck.get("training", {}):
        summary["init_from"] = ck["training"]["init_from"]
    semantic_started = summary["stages"].get("semantic", {}).get("steps_done", 0) > 0
    for st in stages:  # a larger --steps re-opens a finished stage ...
        info = summary["stages"].get(st)
        # ... except the obstacle stage once the semantic network was trained on it: changing
        # G_phi under a trained semantic network would silently break the pair.
        if st == "obstacle" and semantic_started:
            continue
        if info and info.get("done") and info.get("steps_done", 0) < cfg.steps:
            info["done"] = False
    start = {}
    if (out / TRAIN_STATE).exists():
        ts = load_train_state(out, ck)
        st = ts["stage"]
        if st in stages and not summary["stages"].get(st, {}).get("done"):
            start[st] = ts
            net_of(model, st).load_state_dict(ts["net"])
    return summary, start


def init_from(src: Path, model, ema_model, summary, stages) -> dict:
    """A new run that starts from `src`'s weights (TrainConfig.init_from).

    Only settings that leave the learned weights meaningful may differ: self-conditioning, whose
    extra input channels start at zero (so the start computes exactly what `src` did), and the
    default number of sampling steps. Stages this run trains count from 0; a network it does not
    train is `src`'s, trained if src's was (checkpoint.stage_trained reads init_from's steps).
    A semantic network that src trained is never "done" here, so that `--stage semantic --resume`
    after an obstacle-only run trains it on the new G_phi instead of counting `src`'s steps."""
    ck = read_checkpoint_config(src)
    check_palette(ck, src, model.palette)
    theirs, mine = {**LEGACY_MODEL_FIELDS, **ck["model"]}, model.cfg.to_dict()
    diff = sorted(k for k in mine if k not in ("self_condition", "default_steps") and theirs.get(k) != mine[k])
    if diff:
        raise PlmdError(f"--init-from {src} has a different model configuration ({', '.join(diff)}); "
                        "only --self-condition and --default-steps may differ.")
    state = read_weights(src, ck)
    own = model_state(model)
    if set(own) != set(state):
        raise PlmdError(f"--init-from {src}: its networks are not this run's ({len(set(own) ^ set(state))} tensors differ).")
    for name, v in own.items():
        w = state[name]
        if w.shape != v.shape and name.endswith("unet.inp.weight") and w.shape[1] < v.shape[1]:
            state[name] = torch.cat([w, w.new_zeros(w.shape[0], v.shape[1] - w.shape[1], *w.shape[2:])], dim=1)
    for m in (model, ema_model):
        load_model_state(m, state, src / "model.safetensors")
    summary["stages"] = {}  # a network this run does not train is src's: init_from counts its steps
    # Everything behind src's networks, its own init_from included, so that a fine-tune of a
    # fine-tune still knows its semantic network is trained and what the whole budget was.
    steps, seconds = training_budget(ck)
    summary["init_from"] = {"checkpoint": str(src), "steps": steps, "seconds": round(seconds, 2)}
    return summary
