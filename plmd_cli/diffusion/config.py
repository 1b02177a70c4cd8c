"""Every setting of the diffusion package as frozen dataclasses and named tables; no torch here.

The CLI reads its defaults from these classes (so `plmd --help` does not import torch), and a
checkpoint's config.json holds `ModelConfig.to_dict()`, from which the model is rebuilt.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from plmd_cli.core import resources
from plmd_cli.core.errors import PlmdError
from plmd_cli.data.store import SUPERVISIONS

SCHEDULES = ("cosine", "linear", "constant")
FUSIONS = ("spade", "cnn", "attention")
PREDICTIONS = ("x0", "noise")
STAGES = ("obstacle", "semantic", "all")
HEADS = ("image", "categorical")
PRECISIONS = ("auto", "fp32", "bf16")
# "late": density rising linearly to T; "late-end": the same for most of a batch and t = T for a
# share of it (TrainConfig.end_share), the step the first reverse step, the posterior mode and goal
# probabilities read.
T_SAMPLINGS = ("uniform", "late", "late-end")
# Learning rate over a stage's steps: "constant", or "cosine" from --lr down to 0 at the last
# step. A constant rate leaves the weights bouncing around the minimum; annealing it settles
# them (measured 2026-12-22: a 1,500-step cosine anneal lifted both shipped models by ~0.3 dB,
# where 1,000 more steps at the constant rate gained 0.015 dB; see checkpoints/plmd-deep-h420/HISTORY.md).
LR_DECAYS = ("constant", "cosine")
SAMPLERS = ("sde", "ode")  # reverse SDE (stochastic) or probability-flow ODE
CROPS = ("auto", "content", "none")  # how Completer frames a map (see diffusion/complete.py)
VIEW_COUNTS = (1, 2, 4, 8)  # Completer's views: dihedral views of the input a belief is averaged over


def check_choice(option: str, value, allowed) -> None:
    """The one check of a setting with a fixed set of values; `option` as the CLI spells it."""
    if value not in allowed:
        raise PlmdError(f"--{option} must be one of {', '.join(map(str, allowed))}, got {value!r}.")

@dataclass(frozen=True)
class NetConfig:
    in_channels: int = 3
    base: int = 16
    mults: tuple[int, ...] = (1, 2, 2)
    blocks: int = 1  # residual blocks per level
    mid_blocks: int = 1
    guide_channels: int = 0  # 0 = unconditional on any guide
    fusion: str = "spade"
    fusion_hidden: int = 16
    out_channels: int = 0  # 0 = in_channels (an image); a categorical head outputs one logit per class
    # Self-conditioning: extra input channels for the net's own previous x0 estimate (its class
    # probabilities with a categorical head, its x0 image otherwise); 0 = none.
    cond_channels: int = 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mults"] = list(self.mults)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "NetConfig":
        d = dict(d)
        d["mults"] = tuple(d["mults"])
        return cls(**d)


# Named sizes, counted with benchmarks/complete.py (multiply-accumulates of both networks per
# lockstep step). `small` is the CPU default: 1.09 GMACs at 128 px, about 3 s per T = 100
# completion on 2 laptop-class cores. `paper` is sized like the paper's nets: 32 GMACs per step
# at 256 px, near the 34.5 G the paper reports per step.
ARCHITECTURES: dict[str, dict] = {
    "tiny": {"base": 8, "mults": (1, 2), "blocks": 1, "mid_blocks": 1, "fusion_hidden": 8},
    "small": {"base": 16, "mults": (1, 2, 2), "blocks": 1, "mid_blocks": 1, "fusion_hidden": 8},
    "medium": {"base": 32, "mults": (1, 2, 2), "blocks": 1, "mid_blocks": 1, "fusion_hidden": 16},
    "paper": {"base": 32, "mults": (1, 2, 2, 4), "blocks": 2, "mid_blocks": 1, "fusion_hidden": 32},
    # Four downsamplings: at 128 px the bottleneck is 8 x 8 and its 3 x 3 convs see the whole map,
    # so a cell deep inside an unseen room still sees the observed rooms (small's field: ~40 px).
    "deep": {"base": 16, "mults": (1, 2, 4, 8, 8), "blocks": 1, "mid_blocks": 2, "fusion_hidden": 16},
}


@dataclass(frozen=True)
class VariantSpec:
    main: str  # "semantic" | "combined"
    guide: str | None  # "obstacle" | "gray" | None
    oneshot: bool = False  # no chain: one categorical prediction from the masked map (a baseline)


VARIANTS: dict[str, VariantSpec] = {
    "plmd": VariantSpec(main="semantic", guide="obstacle"),
    "ir-sde": VariantSpec(main="combined", guide=None),
    "no-obstacle": VariantSpec(main="semantic", guide=None),
    "strdiffusion": VariantSpec(main="combined", guide="gray"),
    # The learned baseline a user would pick instead of diffusion: a per-cell classifier of the
    # combined label map (PONI / PEANUT style), trained with cross-entropy on unknown cells.
    "oneshot": VariantSpec(main="combined", guide=None, oneshot=True),
}
# Fields older checkpoints lack, with the value they were trained with.
LEGACY_MODEL_FIELDS = {"head": "image", "default_steps": 0, "self_condition": False}
CHANNELS = {"semantic": 3, "combined": 3, "obstacle": 3, "gray": 1}


@dataclass(frozen=True)
class ModelConfig:
    variant: str = "plmd"
    arch: str = "small"
    fusion: str = "spade"
    resolution: int = 128
    T: int = 100
    max_sigma: float = 30 / 255
    schedule: str = "cosine"
    eps: float = 0.005
    # What the UNet outputs before it becomes a noise estimate (see Denoiser): "x0" (default) or
    # "noise" (IR-SDE's raw parameterisation).
    prediction: str = "x0"
    # "image": the UNet outputs a correction to x0 in colour space; "categorical": it outputs one
    # logit per colour the chain can draw, x0_hat is the softmax mix of those palette colours, and
    # training adds cross-entropy (diffusion/model.py, Denoiser). The oneshot variant is always
    # categorical.
    head: str = "image"
    # Reverse steps `plmd complete` and the plug-in take when none are given (0 = T): a strided
    # schedule of this many steps, chosen where quality stops improving (see the model card).
    default_steps: int = 0
    # Self-conditioning (Chen et al., Analog Bits): each reverse step also sees the net's estimate of
    # x0 from the step before, so later steps refine one coherent layout instead of re-guessing it
    # from x_t alone. Training feeds a first, gradient-free estimate to half of the batches.
    self_condition: bool = False

    def validate(self) -> "ModelConfig":
        """Every field checked; resolution 0 (a TrainConfig's "the dataset's") passes until resolved."""
        if self.variant not in VARIANTS:
            raise PlmdError(f"unknown variant '{self.variant}'; choose one of {', '.join(VARIANTS)}.")
        if self.arch not in ARCHITECTURES:
            raise PlmdError(f"unknown architecture '{self.arch}'; choose one of {', '.join(ARCHITECTURES)}.")
        if self.fusion not in FUSIONS:
            raise PlmdError(f"unknown fusion '{self.fusion}'; choose one of {', '.join(FUSIONS)}.")
        if self.schedule not in SCHEDULES:
            raise PlmdError(f"unknown schedule '{self.schedule}'; choose one of {', '.join(SCHEDULES)}.")
        factor = 2 ** (len(ARCHITECTURES[self.arch]["mults"]) - 1)
        if self.resolution != 0 and (self.resolution < factor or self.resolution % factor):
            raise PlmdError(f"--resolution {self.resolution} must be a positive multiple of {factor} for arch '{self.arch}'.")
        if self.T < 1:
            raise PlmdError("T must be at least 1.")
        if not 0 <= self.default_steps <= self.T:
            raise PlmdError(f"--default-steps must lie in 0..T ({self.T}), got {self.default_steps}.")
        if self.prediction not in PREDICTIONS:
            raise PlmdError(f"unknown prediction '{self.prediction}'; choose one of {', '.join(PREDICTIONS)}.")
        check_choice("head", self.head, HEADS)
        if self.self_condition and self.spec.oneshot:
            raise PlmdError("--self-condition needs a diffusion chain; the oneshot variant predicts in one step.")
        if self.categorical and self.prediction != "x0":
            raise PlmdError("a categorical head predicts x0; it cannot be combined with --prediction noise.")
        return self

    @property
    def categorical(self) -> bool:
        return self.head == "categorical" or self.spec.oneshot

    @property
    def spec(self) -> VariantSpec:
        return VARIANTS[self.variant]

    def out_channels(self, kind: str, n_categories: int) -> int:
        """What a net of this chain `kind` outputs: an image, or one logit per drawable class."""
        if not self.categorical:
            return CHANNELS[kind]
        return {"semantic": n_categories + 1, "obstacle": 3}.get(kind, n_categories + 3)

    def guide_net_config(self, n_categories: int) -> NetConfig | None:
        if self.spec.guide is None:
            return None
        out = self.out_channels(self.spec.guide, n_categories)
        return NetConfig(in_channels=CHANNELS[self.spec.guide], guide_channels=0, out_channels=out,
                         cond_channels=out if self.self_condition else 0, **ARCHITECTURES[self.arch])

    def main_net_config(self, n_categories: int) -> NetConfig:
        g = CHANNELS[self.spec.guide] if self.spec.guide else 0
        out = self.out_channels(self.spec.main, n_categories)
        return NetConfig(in_channels=CHANNELS[self.spec.main], guide_channels=g, fusion=self.fusion, out_channels=out,
                         cond_channels=out if self.self_condition else 0, **ARCHITECTURES[self.arch])

    def to_dict(self) -> dict:
        return asdict(self)


# Settings each with one allowed set of values, checked by TrainConfig.validate.
CHOICES = {
    "stage": STAGES,
    "guide_state": ("model", "marginal"),
    "supervision": SUPERVISIONS,
    "loss_weight": ("x0", "uniform"),
    "loss": ("l2", "l1"),
    "precision": PRECISIONS,
    "t_sampling": T_SAMPLINGS,
    "lr_decay": LR_DECAYS,
}


@dataclass(frozen=True)
class TrainConfig:
    """Everything `plmd train` needs; the network and SDE settings are the nested ModelConfig
    (whose `resolution` 0 means the dataset's). `TrainConfig.from_flat` takes both kinds of
    setting by name, as the CLI and TOML files give them."""

    data: str
    out: str
    model: ModelConfig = field(default_factory=lambda: ModelConfig(resolution=0))
    stage: str = "all"
    steps: int = 2000  # per stage
    batch_size: int = 8  # global, over all DDP ranks
    lr: float = 1e-4
    lr_decay: str = "constant"  # "cosine": --lr at step 0 down to 0 at the stage's last step
    betas: tuple[float, float] = (0.9, 0.99)
    ema_decay: float = 0.999
    grad_clip: float = 1.0
    guide_state: str = "model"
    supervision: str = "target"  # "target" (paper: the map at step F) | "truth" (see torch_dataset)
    loss_weight: str = "x0"  # "x0" | "uniform" (see ml_loss)
    loss: str = "l2"  # "l2" | "l1" (IR-SDE's; see the module docstring)
    ce_weight: float = 1.0  # categorical head: weight of the cross-entropy on unknown cells
    t_sampling: str = "uniform"  # "late": t drawn with density rising linearly to T (the no-signal end)
    end_share: float = 0.25  # "late-end": the share of each batch drawn at t = T
    augment: bool = True
    precision: str = "auto"  # autocast: bf16 where the CPU/GPU supports it, fp16 on older GPUs, else fp32
    device: str = "auto"
    seed: int = 0
    ckpt_every: int = 500
    val_every: int = 500
    val_pairs: int = 16  # spread over the val split: 4 pairs of one house told nothing (issue 11)
    val_steps: int = 25  # sampling steps for the validation PSNR
    resume: bool = False
    # A checkpoint whose weights (EMA) a new run starts from; input channels this run's nets add
    # (self-conditioning) start at zero, so the start computes exactly what the source did.
    init_from: str = ""
    max_bad_steps: int = 20  # consecutive non-finite steps before giving up

    @classmethod
    def flat_defaults(cls) -> dict:
        """{setting: default} over TrainConfig and its ModelConfig, as from_flat takes them."""
        from plmd_cli.core.config import defaults_of

        train = defaults_of(cls)
        return {**asdict(train.pop("model")), **train}

    @classmethod
    def from_flat(cls, **settings) -> "TrainConfig":
        """TrainConfig(data=..., arch=..., lr=...): ModelConfig fields are routed to `model`."""
        model_keys = {f.name for f in fields(ModelConfig)}
        model = {k: settings.pop(k) for k in list(settings) if k in model_keys}
        if "betas" in settings:
            settings["betas"] = tuple(settings["betas"])
        return cls(model=ModelConfig(**{"resolution": 0, **model}), **settings)

    def validate(self) -> "TrainConfig":
        for name, allowed in CHOICES.items():
            check_choice(name.replace("_", "-"), getattr(self, name), allowed)
        if self.steps < 1 or self.batch_size < 1 or self.val_pairs < 1:
            raise PlmdError("--steps, --batch-size and --val-pairs must be at least 1.")
        if not 0.0 < self.end_share <= 1.0:
            raise PlmdError(f"--end-share must lie in (0, 1], got {self.end_share}.")
        self.model.validate()
        return self

    def model_config(self, resolution: int) -> ModelConfig:
        """The model settings at the training resolution (the dataset's unless one was given)."""
        return replace(self.model, resolution=self.model.resolution or resolution).validate()

    def stages(self) -> list[str]:
        """The stages this run trains, in order (variants without a guide have only the main one)."""
        if VARIANTS[self.model.variant].guide is None:
            if self.stage == "obstacle":
                raise PlmdError(f"variant '{self.model.variant}' has no obstacle/guide network; use --stage semantic or all.")
            return ["semantic"]
        return ["obstacle", "semantic"] if self.stage == "all" else [self.stage]


# The shipped model that every command uses when no --checkpoint is given (PLMD_CHECKPOINT overrides).
DEFAULT_CHECKPOINT = "plmd-deep-h420"


def default_checkpoint_dir() -> Path:
    """The checkpoint folder used when none is named: $PLMD_CHECKPOINT, else ./checkpoints/<default>
    in the working directory, else the copy installed with plmd (the order is documented in
    plmd_cli.core.resources). PlmdError, naming the places tried, when there is none."""
    return resources.default_checkpoint(DEFAULT_CHECKPOINT)
