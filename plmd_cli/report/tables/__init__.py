"""The report's tables by name: what each shows and the builder that lays it out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from plmd_cli.report.tables import efficiency, gain, maps, nav, transfer, variants


@dataclass(frozen=True)
class TableDef:
    build: Callable  # (ctx[, task]) -> Table
    about: str
    paper: str  # where the layout comes from
    task: str | None = None  # the one task of a single-task table (overridable with --task)


TABLES: dict[str, TableDef] = {
    "main": TableDef(nav.main, "SR / SPL of each strategy with and without PLMD, per task", "Table 1"),
    "diffusion": TableDef(nav.diffusion, "IR-SDE vs StrDiffusion vs PLMD: SR, SPL and PSNR", "Table 2", "mron"),
    "ablations": TableDef(nav.ablations, "w/o G_phi, w/o obstacle map, w/o clustering, image replacement", "Table 3"),
    "frequency": TableDef(nav.frequency, "Diffuse@[x,y] schedules: SR, SPL, mean steps (--plot draws it)", "Figure 5"),
    "cluster-weights": TableDef(nav.cluster_weights, "density / size / distance weights of goal clusters",
                                "appendix, cluster weights", "mron"),
    "steps": TableDef(nav.steps, "diffusion steps T: SR and time", "appendix, Tables A.14", "iin"),
    "network": TableDef(nav.network, "CNN vs attention vs SPADE fusion: SR and time", "appendix, network ablation", "iin"),
    "memorization": TableDef(maps.memorization, "PLMD vs nearest-neighbour retrieval on unknown cells", "Table 5"),
    "quality": TableDef(maps.quality, "every evaluate variant and metric (the README's table)", "README"),
    "goals": TableDef(maps.goals, "goal hit rate per goal category, per method", "README"),
    "efficiency": TableDef(lambda ctx: [efficiency.flops(ctx), efficiency.time_share(ctx)],
                           "FLOPs and time per completion; PLMD's share of navigation time", "Table 4 and A.8"),
    "gain": TableDef(gain.gain, "paired dSR / dSPL of each plug-in against its strategy alone, gap to oracle-map closed",
                     "issue 30 (the paper's 29 % / 50 % of the gap)"),
    "transfer": TableDef(transfer.transfer, "every PLMD model on every held-out set: paired against free-fill, chance "
                         "and the reference model", "issue 31"),
    "variants": TableDef(variants.variants, "every model against the reference (--checkpoint) on the same pairs and "
                         "episodes: the paired differences behind Tables 2 and 3", "issue 33"),
}


def build_tables(name: str, ctx, task: str | None = None) -> list:
    d = TABLES[name]
    out = d.build(ctx, task or d.task) if d.task else d.build(ctx)
    return out if isinstance(out, list) else [out]
