"""What a report cell asks for: which model, which navigation settings, which task and strategy.

A cell of a paper table is a question ("MRON with MCoCoNav, assisted by the ir-sde model, default
schedule"); a spec is that question as a value, so the same spec finds the records that answer it
(select.py) and the command that would produce one (plan.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from plmd_cli.diffusion.config import VARIANTS
from plmd_cli.localize.cluster import ClusterWeights
from plmd_cli.nav.plugin_options import PAPER_BELIEF, PAPER_GOAL

# Marks the PSNR cells of a model whose output cannot be judged by PSNR (a footnote in every format).
MARK_CATEGORIES_ONLY = "\u00b6"
CATEGORIES_ONLY_NOTE = ("the model draws object categories only (w/o obstacle map: no chain draws floor or walls), so the "
                        "cells it did not see stay unknown and PSNR counts each unseen floor and wall cell as wrong: a "
                        "property of its output, not of its quality; compare it on mIoU and goal hits")


def mark_psnr(cell, variant: str | None):
    """The PSNR cell of a model of `variant`, marked when that model's output holds no floor or walls
    where the input was unknown (its PSNR then measures that, not the model)."""
    spec = VARIANTS.get(variant or "")
    if cell.value is None or spec is None or spec.main == "combined" or spec.guide == "obstacle":
        return cell
    return replace(cell, marks=cell.marks + (MARK_CATEGORIES_ONLY,))


TASKS = ("on", "iin", "mron")
TASK_LABELS = {"on": "ON", "iin": "IIN", "mron": "MRON"}
# The strategy PLMD plugs into for each task in the ablation tables (the paper: OpenFMNav / MCoCoNav
# for ON, IEVE for IIN, MCoCoNav for MRON); `plmd report --strategy on=fbe` picks another.
BASE_STRATEGIES = {"on": "prior", "iin": "iin", "mron": "mcoconav"}
STRATEGY_LABELS = {"fbe": "FBE", "prior": "Prior (L3MVN)", "iin": "IIN (IEVE)", "mcoconav": "MCoCoNav",
                   "oracle-map": "GT label maps"}
# Environment steps per global (long-term goal) step, paper section 4.1: Diffuse@[x, y] counts in these.
GLOBAL_STEP = {"on": 25, "iin": 10, "mron": 25}

# The PLMD assist's defaults (issue 12, paper 4.2): from step 100, every 50 steps, clustering on.
DEFAULT_DIFFUSE = (100, 50)
DEFAULT_WEIGHTS = (ClusterWeights().density, ClusterWeights().size, ClusterWeights().distance)


def weights_key(weights) -> tuple[float, float, float]:
    """Weights compared at 3 decimals: 0.33 written as 0.3300000001 is still 0.33."""
    return tuple(round(float(w), 3) for w in weights)  # type: ignore[return-value]


def weights_label(weights) -> str:
    return " / ".join(f"{w:g}" for w in weights_key(weights))


@dataclass(frozen=True, order=True)
class ModelSpec:
    """A completion model by what it is (the paper's ablation axes), not by which file holds it."""

    variant: str = "plmd"
    fusion: str = "spade"
    T: int = 100

    @property
    def has_guide(self) -> bool:
        return VARIANTS[self.variant].guide is not None if self.variant in VARIANTS else False

    def matches(self, variant: str | None, fusion: str | None, T: int | None) -> bool:
        # Fusion only exists where a guide network feeds the main one.
        return (variant == self.variant and T == self.T
                and (not self.has_guide or fusion == self.fusion))

    def name(self, default: "ModelSpec") -> str:
        """Folder-name part: 'plmd' for the default, else what differs ('ir-sde', 'fusion-cnn', 'T50')."""
        parts = []
        if self.variant != default.variant:
            parts.append(self.variant)
        if self.has_guide and self.fusion != default.fusion:
            parts.append(f"fusion-{self.fusion}")
        if self.T != default.T:
            parts.append(f"T{self.T}")
        return "-".join(parts) or self.variant

    def label(self) -> str:
        return f"{self.variant}" + (f"/{self.fusion}" if self.has_guide else "") + f"/T{self.T}"


@dataclass(frozen=True)
class AssistSpec:
    """How PLMD assists a strategy (run.json's "plmd" block)."""

    model: ModelSpec = field(default_factory=ModelSpec)
    diffuse: tuple[int, int] = DEFAULT_DIFFUSE
    steps: int | None = None  # sampling steps; None = the model's default (default_steps, else T)
    samples: int = 1  # completions voted per call
    clustering: bool = True
    image_replacement: bool = False
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS
    # The paper's tables ask for the paper's plug-in; `plmd report gain` shows the product's beside it.
    goal: str = PAPER_GOAL  # how the belief steers (plmd_cli.nav.config.AssistConfig)
    belief: str = PAPER_BELIEF


@dataclass(frozen=True)
class NavSpec:
    task: str
    strategy: str
    plmd: AssistSpec | None = None


# What fills a missing cell; plan.py turns these into commands.
@dataclass(frozen=True)
class NavNeed:
    spec: NavSpec
    scene_set: str | None = None  # the column's scene set (None: navigate's default episodes)
    episodes_file: str | None = None  # an episodes file of that scene set, from an existing run
    episodes_count: int | None = None  # how many of its episodes that run used
    # Commands that finish an unfinished run (its recorded command; a missing shard's with that
    # --shard), with a note saying what they finish; empty: a fresh run.
    resume: tuple[tuple[str, ...], ...] = ()
    resume_note: str = ""


@dataclass(frozen=True)
class EvalNeed:
    model: ModelSpec  # the evaluation of this model (its run also scores every baseline)
    variant: str = "plmd"  # "oneshot": the learned baseline, scored on its own (evaluate --oneshot)


@dataclass(frozen=True)
class BenchNeed:
    kind: str  # "complete" | "navigate": benchmarks/<kind>.py
