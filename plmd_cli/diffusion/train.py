"""Two-stage training (paper 3.2): the guide (obstacle) network first, then, with it frozen, the
main (semantic) network conditioned on the guide chain's state at tau-1.

Loss: IR-SDE's maximum-likelihood objective, the distance between the network's reverse step and
the optimal reverse state x*_{t-1}, with two departures, both measured on runs/data-h60 (obstacle
net, unknown cells of val pairs, 128 px):
- The network's reverse step is the optimal reverse state at its own x0 estimate,
  x*_{t-1}(x_t, x0_hat) - the exact Gaussian-posterior step the sampler takes. IR-SDE takes an
  Euler-Maruyama step with the predicted score instead; that step misses x*_{t-1} even at the true
  x0, by a noise-dependent residual worth 0.47 x0 units at t = T, more than the free/unknown
  contrast the network has to learn there.
- Squared error (`loss="l2"`, default) instead of IR-SDE's L1. L1 makes x0_hat the per-pixel
  median of p(x0 | x_t), L2 its mean, and the reverse SDE is built on the mean. At large t an
  unseen cell is outside the house (white) more often than any single other class, and the L1
  nets settled on white: trained at t = T only for 300 steps, L1 gave x0_hat = 0.999 in unknown
  cells, L2 0.87 (true mean 0.80); after 400 steps of ordinary training the L1 net's sampled chains
  were 100 % white in unknown cells, the L2 net's 34 % white / 45 % free / 20 % obstacle (true
  45 / 40 / 16).

The guide state c_{tau-1} the main network sees during training (`guide_state`):
- `model` (default): draw c_tau from the obstacle SDE's marginal around the true c, then take one
  stochastic reverse step with the frozen G_phi. This is exactly the kind of state the semantic
  network receives at inference (a G_phi-produced chain state carrying G_phi's own errors and the
  chain's noise level), for the price of one no-grad guide evaluation per batch.
- `marginal`: draw c_{tau-1} from the marginal around the true c (what a perfect G_phi would
  produce); cheaper, but hides G_phi's errors from the semantic network.

Determinism and exact resume: every random draw of step k (batch indices, augmentation, t, noise)
comes from a generator seeded with (seed, stage, k), and the global batch is drawn in full and
sliced per rank, so N steps + resume + N steps == 2N steps, and DDP over W ranks equals one
process on the same global batch.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_save_png
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.checkpoint import save_checkpoint, stage_trained
from plmd_cli.diffusion.device import autocast_dtype, precision_name, resolve_device
from plmd_cli.diffusion.config import STAGES, TrainConfig
from plmd_cli.diffusion.model import PlmdModel
from plmd_cli.diffusion.run_start import init_from, net_of, restore
from plmd_cli.diffusion.sample import predict_labels, sample_guide_chain
from plmd_cli.labelmap import UNKNOWN

# ---- distributed ------------------------------------------------------------------------------


@dataclass
class Dist:
    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0


def setup_dist(device: str) -> Dist:
    """Detect torchrun's environment; gloo on CPU, nccl on GPU."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    dev = resolve_device(device)
    if world <= 1:
        return Dist(0, 1, dev)
    import torch.distributed as dist

    rank = int(os.environ["RANK"])
    if dev.type == "cuda":
        local = int(os.environ.get("LOCAL_RANK", rank))
        dev = torch.device("cuda", local)
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo", rank=rank, world_size=world)
    return Dist(rank, world, dev)


# ---- per-step randomness --------------------------------------------------------------------


def step_generator(seed: int, stage: str, step: int) -> torch.Generator:
    mix = np.random.SeedSequence([seed, STAGES.index(stage), step]).generate_state(1)[0]
    return torch.Generator().manual_seed(int(mix))


def augment_labels(labels: torch.Tensor, rot: torch.Tensor, flip: torch.Tensor) -> torch.Tensor:
    """Per-item rot90 (k quarter turns) and horizontal flip of (B, 2, H, W) label stacks."""
    out = []
    for i in range(labels.shape[0]):
        x = torch.rot90(labels[i], int(rot[i]), dims=(-2, -1))
        out.append(torch.flip(x, dims=(-1,)) if flip[i] else x)
    return torch.stack(out)


@dataclass
class Batch:
    target: torch.Tensor  # (b, H, W) long
    input: torch.Tensor
    t: torch.Tensor  # (b,)
    noise_main: torch.Tensor
    noise_guide: torch.Tensor | None
    z_guide: torch.Tensor | None
    self_cond: bool = False  # this step's nets first estimate x0 without grad, then learn from it


def draw_batch(ds: LabelMapPairs, model: PlmdModel, cfg: TrainConfig, stage: str, step: int, dist: Dist) -> Batch:
    """The global batch of `step`, drawn in full from its own generator; this rank's slice."""
    g = step_generator(cfg.seed, stage, step)
    B, R = cfg.batch_size, ds.resolution
    idx = torch.randint(len(ds), (B,), generator=g)
    rot = torch.randint(4, (B,), generator=g)
    flip = torch.randint(2, (B,), generator=g)
    T = model.sde.T
    if cfg.t_sampling in ("late", "late-end"):  # density rising linearly towards t = T, where x_t says least
        t = torch.ceil(T * torch.rand(B, generator=g, dtype=torch.float64).sqrt()).long().clamp(1, T)
        if cfg.t_sampling == "late-end":
            t = torch.where(torch.rand(B, generator=g) < cfg.end_share, T, t)
    else:
        t = torch.randint(1, T + 1, (B,), generator=g)
    c_main = model.codec.luts[model.cfg.spec.main].shape[1]
    noise_main = torch.randn((B, c_main, R, R), generator=g)
    noise_guide = z_guide = None
    if model.has_guide:
        c_guide = model.codec.luts[model.cfg.spec.guide].shape[1]
        noise_guide = torch.randn((B, c_guide, R, R), generator=g)
        z_guide = torch.randn((B, c_guide, R, R), generator=g)
    # Drawn last, and only for self-conditioned models, so every other run's batches stay as they were.
    self_cond = bool(torch.rand((), generator=g) < 0.5) if model.cfg.self_condition else False
    b = B // dist.world
    sl = slice(dist.rank * b, (dist.rank + 1) * b)
    pairs = [ds.labels(int(i)) for i in idx[sl]]
    labels = torch.stack([torch.from_numpy(np.stack(p).astype(np.int64)) for p in pairs])  # (b, 2, R, R)
    if cfg.augment:
        labels = augment_labels(labels, rot[sl], flip[sl])
    dev = dist.device
    opt = lambda x: None if x is None else x[sl].to(dev)  # noqa: E731
    return Batch(labels[:, 0].to(dev), labels[:, 1].to(dev), t[sl].to(dev), noise_main[sl].to(dev),
                 opt(noise_guide), opt(z_guide), self_cond)


def learning_rate(cfg: TrainConfig, step: int) -> float:
    """The rate of (0-based) `step` of a stage of cfg.steps steps under cfg.lr_decay. A function
    of the step alone, so a resumed run continues the same schedule."""
    if cfg.lr_decay == "cosine":
        return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * step / cfg.steps))
    return cfg.lr


# ---- losses -----------------------------------------------------------------------------------


def x0_coefficient(sde, t: torch.Tensor) -> torch.Tensor:
    """The weight x0 has in x*_{t-1} = a x_t + b x0 + c mu: b is ~1 at t = 1 and ~1e-3 at t = T."""
    ones = torch.ones((t.shape[0], 1), dtype=torch.float64)
    zeros = torch.zeros_like(ones)
    return sde.optimal_reverse_state(zeros, ones, zeros, t.cpu())[:, 0]


def masked_cross_entropy(logits: torch.Tensor, classes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean cross-entropy over the cells where `mask` (B, H, W) is true (the unknown ones: the
    observed cells are pasted back unchanged, so they need no teaching)."""
    ce = torch.nn.functional.cross_entropy(logits.float(), classes, reduction="none")
    m = mask.float()
    return (ce * m).sum() / m.sum().clamp(min=1.0)


def ml_loss(sde, net: Callable, x0, mu, t, noise, guide=None, weighting: str = "x0", norm: str = "l2",
            head: dict | None = None, self_cond: bool = False) -> torch.Tensor:
    """Weighted distance between the reverse step at the predicted x0 and x*_{t-1} (module docstring).

    Both steps are x*_{t-1}, which is linear in x0, so their difference is b_t (x0_hat - x0) and is
    computed in that form (the difference of two near-equal states loses float32 digits at large t).
    Per-t weights (paper eq. 3): "x0" divides b_t out, so every t counts as a mean x0 error -
    otherwise the late, noisiest steps, where the layout of unseen rooms is decided, get almost no
    gradient; "uniform" keeps b_t, IR-SDE's choice.

    A categorical head (`head` = {"colors", "classes", "unknown", "ce_weight"}) has x0_hat =
    softmax @ colors, read straight from its logits, and adds ce_weight x masked_cross_entropy.

    With `self_cond` the net first estimates x0 with no estimate and no gradient, then is trained
    on the same x_t given that estimate: at sampling time each step gets the previous step's.
    """
    xt = sde.sample_xt(x0, mu, t, noise)
    args = (xt, mu, t) if guide is None else (xt, mu, t, guide)
    estimate = None
    if self_cond:
        with torch.no_grad():
            first, first_logits = net(*args, with_logits=True)
            first_probs = None if first_logits is None else first_logits.softmax(1)
            estimate = _denoiser(net).self_cond_signal(xt, mu, t, first, first_probs)
    kw = {} if estimate is None else {"self_cond": estimate}
    if head is None:
        x0_hat = sde.x0_from_noise(xt, net(*args, **kw).float(), mu, t)
    else:
        _, logits = net(*args, with_logits=True, **kw)
        x0_hat = torch.einsum("bkhw,kc->bchw", logits.softmax(1), head["colors"])
    power = 2 if norm == "l2" else 1
    err = (x0_hat - x0).abs().pow(power).flatten(1).mean(1)
    if weighting == "uniform":
        err = err * x0_coefficient(sde, t).pow(power).to(err.device, err.dtype)
    loss = err.mean()
    if head is not None and head["ce_weight"] > 0:
        loss = loss + head["ce_weight"] * masked_cross_entropy(logits, head["classes"], head["unknown"])
    return loss


def _denoiser(net):
    """The Denoiser inside a DDP wrapper (or the net itself)."""
    return getattr(net, "module", net)


@torch.no_grad()
def guide_state_for_training(model: PlmdModel, batch: Batch, mode: str) -> torch.Tensor:
    """c_{tau-1} for the main network (see the module docstring for why `model` is the default).

    A self-conditioned G_phi takes this step without an estimate of its own (the sampler gives it
    the previous step's): one pass, not two, for a state that is close either way."""
    sde, codec = model.sde, model.codec
    c0, mu_c = codec.guide(batch.target), codec.guide(batch.input)
    if mode == "marginal":
        return sde.sample_xt(c0, mu_c, batch.t - 1, batch.noise_guide)
    ct = sde.sample_xt(c0, mu_c, batch.t, batch.noise_guide)
    noise_pred = model.guide_net(ct, mu_c, batch.t).float()
    # The sampler's own step (bridge_std is 0 at t = 1, so the last step adds no noise).
    return sde.strided_step(ct, noise_pred, batch.t, batch.t - 1, mu_c, batch.z_guide, clip=(0.0, 1.0))


def stage_loss(model: PlmdModel, net: Callable, stage: str, batch: Batch, cfg: "TrainConfig") -> torch.Tensor:
    sde, codec, spec = model.sde, model.codec, model.cfg.spec
    kind = spec.guide if stage == "obstacle" else spec.main
    unknown = batch.input == UNKNOWN
    if spec.oneshot:  # one prediction from the masked map: x_t = mu at t = T, nothing to denoise
        mu = codec.image(batch.input, kind)
        _, logits = net(mu, mu, torch.full_like(batch.t, sde.T), with_logits=True)
        return masked_cross_entropy(logits, codec.classes(batch.target, kind), unknown)
    head = None
    if model.cfg.categorical:
        head = {"colors": codec.candidates[kind][0].to(batch.target.device), "unknown": unknown,
                "classes": codec.classes(batch.target, kind), "ce_weight": cfg.ce_weight}
    if stage == "obstacle":
        return ml_loss(sde, net, codec.guide(batch.target), codec.guide(batch.input), batch.t, batch.noise_guide,
                       weighting=cfg.loss_weight, norm=cfg.loss, head=head, self_cond=batch.self_cond)
    guide = guide_state_for_training(model, batch, cfg.guide_state) if model.has_guide else None
    return ml_loss(sde, net, codec.main(batch.target), codec.main(batch.input), batch.t, batch.noise_main, guide,
                   weighting=cfg.loss_weight, norm=cfg.loss, head=head, self_cond=batch.self_cond)


# ---- validation -------------------------------------------------------------------------------


def masked_psnr(pred: torch.Tensor, target: torch.Tensor, unknown: torch.Tensor) -> float:
    """PSNR (MAX = 1) over unknown pixels of (B, C, H, W) images; `unknown` is (B, 1, H, W) bool."""
    m = unknown.expand_as(pred).float()
    mse = (((pred - target) ** 2) * m).sum() / m.sum().clamp(min=1)
    return float(10 * torch.log10(1.0 / mse.clamp(min=1e-10)))


def spread_indices(total: int, k: int) -> list[int]:
    """k indices spread evenly over range(total), first and last included (all when k >= total)."""
    if k >= total:
        return list(range(total))
    return [int(i) for i in np.linspace(0, total - 1, k).round()]  # steps >= 1 apart: distinct


@torch.no_grad()
def validate(model: PlmdModel, ds: LabelMapPairs, stage: str, cfg: TrainConfig, device) -> dict:
    """Loss on cfg.val_pairs val pairs at fixed t/noise, and PSNR of full sampling on them. The
    pairs are spread evenly over the split: its first ones are snapshots of one episode."""
    pairs = [ds.labels(i) for i in spread_indices(len(ds), cfg.val_pairs)]
    n = len(pairs)
    target = torch.stack([torch.from_numpy(p[0].astype(np.int64)) for p in pairs]).to(device)
    inp = torch.stack([torch.from_numpy(p[1].astype(np.int64)) for p in pairs]).to(device)
    g = torch.Generator().manual_seed(cfg.seed + 12345)
    R, codec = ds.resolution, model.codec
    t = torch.randint(1, model.sde.T + 1, (n,), generator=g).to(device)
    cm = codec.luts[model.cfg.spec.main].shape[1]
    cg = codec.luts[model.cfg.spec.guide].shape[1] if model.has_guide else 1
    batch = Batch(target, inp, t, torch.randn((n, cm, R, R), generator=g).to(device),
                  torch.randn((n, cg, R, R), generator=g).to(device), torch.randn((n, cg, R, R), generator=g).to(device))
    net = model.guide_net if stage == "obstacle" else model.main_net
    loss = float(stage_loss(model, net, stage, batch, cfg))
    unknown = (inp == UNKNOWN)[:, None]
    gen = torch.Generator().manual_seed(cfg.seed)
    if stage == "obstacle":
        c = sample_guide_chain(model, codec.guide(inp), cfg.val_steps, "sde", gen)
        psnr = masked_psnr(c, codec.guide(target), unknown)
    else:
        labels = predict_labels(model, inp, cfg.val_steps, "sde", gen)
        psnr = masked_psnr(codec.image(labels, "combined"), codec.image(target, "combined"), unknown)
        shown = slice(0, 4)  # rows: input | prediction | target, for the first four
        preview = torch.cat([codec.image(inp[shown], "combined"), codec.image(labels[shown], "combined"),
                             codec.image(target[shown], "combined")], dim=3)
        out = {"val_loss": round(loss, 6), "val_psnr": round(psnr, 3)}
        out["_preview"] = (preview.permute(0, 2, 3, 1).reshape(-1, preview.shape[3], 3).cpu().numpy() * 255).round()
        return out
    return {"val_loss": round(loss, 6), "val_psnr": round(psnr, 3)}


# ---- the loop ---------------------------------------------------------------------------------


def train(cfg: TrainConfig, on_progress: Callable[[str, int, int, dict], None] | None = None) -> dict:
    """Train the requested stage(s) and write the checkpoint folder; returns the training summary."""
    cfg.validate()
    dist = setup_dist(cfg.device)
    if cfg.batch_size % dist.world:
        raise PlmdError(f"--batch-size {cfg.batch_size} must be divisible by the {dist.world} DDP processes.")
    torch.manual_seed(cfg.seed)  # network initialisation: identical on every rank
    # The first run on a dataset decodes every pair once into its disk cache: report that as stage "cache".
    on_decode = (lambda k, n: on_progress("cache", k, n, {})) if on_progress is not None and dist.main else None
    ds = LabelMapPairs(cfg.data, split="train", resolution=cfg.model.resolution or None, supervision=cfg.supervision,
                       on_decode=on_decode)
    try:
        val = LabelMapPairs(cfg.data, split="val", resolution=ds.resolution, supervision=cfg.supervision,
                            on_decode=on_decode)
    except PlmdError:
        val = None  # a dataset without a val split still trains; validation is skipped
    model = PlmdModel(cfg.model_config(ds.resolution), ds.palette)
    out = Path(cfg.out)
    summary: dict = {"train_config": _jsonable_config(cfg), "dataset": str(cfg.data),
                     "dataset_pairs": {"train": len(ds), "val": len(val) if val else 0}, "stages": {}}
    ema_model = copy.deepcopy(model)
    start: dict = {}
    stages = cfg.stages()
    if cfg.init_from and not (out / "config.json").exists():
        summary = init_from(Path(cfg.init_from), model, ema_model, summary, stages)
    elif cfg.resume or (stages == ["semantic"] and model.has_guide):
        summary, start = restore(out, cfg, model, ema_model, summary, stages, required=cfg.resume)
    model.to(dist.device)
    ema_model.to(dist.device)

    for stage in stages:
        if summary["stages"].get(stage, {}).get("done"):
            continue
        if stage == "semantic" and model.has_guide:
            if not stage_trained(summary, "obstacle"):
                raise PlmdError(f"{out} has no trained obstacle network; run `plmd train --stage obstacle` first (same --out).")
            # The frozen G_phi is the EMA obstacle network, the one sampling uses.
            model.guide_net.load_state_dict(ema_model.guide_net.state_dict())
        _train_stage(cfg, dist, ds, val, model, ema_model, stage, summary, start.get(stage), on_progress)
    if dist.world > 1:
        torch.distributed.barrier()
    return summary


def _jsonable_config(cfg: TrainConfig) -> dict:
    d = asdict(cfg)
    d["betas"] = list(cfg.betas)
    return d


def _upscale(img: np.ndarray, min_width: int = 384) -> np.ndarray:
    k = max(1, min_width // img.shape[1])
    return np.kron(img, np.ones((k, k, 1), dtype=np.uint8))


def _train_stage(cfg, dist, ds, val, model, ema_model, stage, summary, resume_state, on_progress):
    net = net_of(model, stage)
    ema_net = net_of(ema_model, stage)
    for p in model.parameters():
        p.requires_grad_(False)
    for p in net.parameters():
        p.requires_grad_(True)
    model.eval()
    net.train()
    # channels_last lets oneDNN skip a layout conversion around every conv (CPU and GPU).
    net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, betas=cfg.betas)
    amp_dtype = autocast_dtype(cfg.precision, dist.device)
    use_amp = amp_dtype is not None
    summary["precision"] = precision_name(amp_dtype)
    scaler = torch.amp.GradScaler("cuda", enabled=amp_dtype == torch.float16)
    step0 = 0
    info = summary["stages"].setdefault(stage, {"steps_done": 0, "done": False, "history": []})
    if resume_state is not None:
        opt.load_state_dict(resume_state["opt"])
        scaler.load_state_dict(resume_state["scaler"]) if resume_state.get("scaler") else None
        step0 = int(resume_state["step"])
        info.update(resume_state["info"])
    elif info.get("steps_done", 0) > 0:
        # Finished earlier with fewer steps and --resume asked for more: continue from the EMA weights.
        step0 = int(info["steps_done"])
        net.load_state_dict(ema_net.state_dict())
    train_net: Callable = net
    if dist.world > 1:
        from torch.nn.parallel import DistributedDataParallel as DDP

        train_net = DDP(net, device_ids=[dist.device.index] if dist.device.type == "cuda" else None)

    bad = 0
    t_start, last_loss = time.perf_counter(), float("nan")
    losses: list[float] = []
    for step in range(step0, cfg.steps):
        batch = draw_batch(ds, model, cfg, stage, step, dist)
        for group in opt.param_groups:
            group["lr"] = learning_rate(cfg, step)
        with torch.autocast(dist.device.type, dtype=amp_dtype or torch.bfloat16, enabled=use_amp):
            loss = stage_loss(model, train_net, stage, batch, cfg)
        opt.zero_grad(set_to_none=True)
        scaler.scale(loss).backward()
        scaler.unscale_(opt)
        # The norm is computed from DDP-averaged gradients, so every rank takes the same decision.
        gnorm = torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
        if not torch.isfinite(gnorm) or not torch.isfinite(loss.detach()):
            bad += 1
            opt.zero_grad(set_to_none=True)
            scaler.update()
            if bad >= cfg.max_bad_steps:
                raise PlmdError(f"training diverged: {bad} consecutive steps with non-finite loss or gradients; lower --lr.")
            continue
        bad = 0
        scaler.step(opt)
        scaler.update()
        with torch.no_grad():
            for pe, p in zip(ema_net.parameters(), net.parameters()):
                pe.lerp_(p, 1 - cfg.ema_decay)
        last_loss = float(loss.detach())
        losses.append(last_loss)
        done = step + 1
        info["steps_done"] = done
        status = {"loss": last_loss}
        if val is not None and dist.main and (done % cfg.val_every == 0 or done == cfg.steps):
            metrics = validate(ema_model, val, stage, cfg, dist.device)
            preview = metrics.pop("_preview", None)
            if preview is not None:
                atomic_save_png(Path(cfg.out) / "val_preview.png", _upscale(preview.astype(np.uint8)))
            info["history"].append({"step": done, "train_loss": round(float(np.mean(losses)), 6), **metrics})
            losses = []
            status.update(metrics)
        if done % cfg.ckpt_every == 0 or done == cfg.steps:
            info["done"] = done == cfg.steps
            info["final_loss"] = round(last_loss, 6)
            info["seconds"] = round(info.get("seconds", 0.0) + time.perf_counter() - t_start, 2)
            t_start = time.perf_counter()
            if dist.main:
                state = {"stage": stage, "step": done, "net": {k: v.cpu() for k, v in net.state_dict().items()},
                         "opt": opt.state_dict(), "scaler": scaler.state_dict(), "info": copy.deepcopy(info)}
                save_checkpoint(cfg.out, ema_model, summary, state)
        if on_progress is not None and dist.main:
            on_progress(stage, done, cfg.steps, status)
