"""Map-quality tables from `plmd evaluate` records: Table 5 (memorization) and the README's table.

Every row of one table is read, where possible, from the evaluation that scored the default
checkpoint, so that all rows are scored on the same pairs (select.Context.evaluation).
"""

from __future__ import annotations

from plmd_cli.report.cells import Column, Row, Table
from plmd_cli.report.select import Context

VARIANT_LABELS = {
    "unknown": "unknown left unknown",
    "free": "unknown filled as free",
    "nn_top1": "nearest neighbour, top-1",
    "nn_top5_oracle": "nearest neighbour, top-5 oracle",
    "oneshot": "one-shot per-cell classifier",
    "chance": "chance (random in-house cell)",
    "layout_oracle": "layout oracle: the unseen rooms known",
    "walls_oracle": "walls oracle: unseen walls known, not room types",
    "plmd": "PLMD",
    "plmd_mode": "PLMD, posterior mode",
}
ORACLE_LABELS = frozenset(VARIANT_LABELS[v] for v in ("layout_oracle", "walls_oracle"))  # report/oracle.ORACLES


def memorization(ctx: Context) -> Table:
    columns = [Column("psnr", "PSNR", (), "mean", 2), Column("obstacle_iou", "Obstacle IoU", (), "mean", 2),
               Column("semantic_miou", "Semantic mIoU", (), "mean", 3), Column("boundary_f1", "Boundary F1", (), "mean", 2)]
    table = Table("memorization", "Table 5: nearest-neighbour memorization check",
                  "Held-out val pairs; every metric on the cells unknown in the input only; PSNR in dB.",
                  ("Method",), columns)
    for variant, label in (("nn_top1", "Top-1 retrieved training target"),
                           ("nn_top5_oracle", "Top-5 retrieved training oracle"), ("plmd", "PLMD")):
        table.rows.append(Row((label,), {c.key: ctx.eval_cell(variant, c.key) for c in columns}))
    return table


QUALITY_COLUMNS = (
    Column("psnr", "PSNR unknown", (), "mean", 2), Column("psnr_full", "PSNR full", (), "mean", 2),
    Column("obstacle_iou", "obstacle IoU", (), "mean", 2), Column("semantic_miou", "semantic mIoU", (), "mean", 3),
    Column("boundary_f1", "boundary F1", (), "mean", 2), Column("accuracy", "accuracy", (), "mean", 2),
    Column("accuracy_all", "accuracy, all unknown", (), "mean", 2),
    Column("goal_hit_rate", "goal hit rate", (), "rate", 3),
    Column("goal_hit_rate_prob", "goal hit (probabilities)", (), "rate", 3),
)


def quality(ctx: Context) -> Table:
    table = Table("quality", "Map quality against the baselines (the README's evaluation table)",
                  "Held-out val pairs, against the reference on the cells unknown in the input that it knows (with the "
                  "true layout: the house); accuracy, all unknown: every unknown cell, the outside included; PSNR in dB "
                  "(full: the whole map); goal hit: the best goal cluster within 1 m of a hidden goal, over goal trials "
                  "(probabilities: the place with the most goal probability within 1 m).",
                  ("method",), list(QUALITY_COLUMNS))
    for variant, label in VARIANT_LABELS.items():
        cells = {c.key: ctx.eval_cell(variant, c.key, rate=c.kind == "rate") for c in QUALITY_COLUMNS}
        table.rows.append(Row((label,), cells))
    return table


# Each method's own way of picking a goal place: its completion's goal clusters, or for a model with
# per-category probabilities the 1 m disc of most goal probability (chance: a random in-house cell).
GOAL_ROWS = (
    ("chance", "goal_hit_rate", "chance (random in-house cell)"),
    ("nn_top1", "goal_hit_rate", "nearest neighbour, top-1"),
    ("oneshot", "goal_hit_rate_prob", "one-shot per-cell classifier, probabilities"),
    ("plmd", "goal_hit_rate", "PLMD, goal clusters of one sample"),
    ("plmd", "goal_hit_rate_prob", "PLMD, probabilities"),
    ("walls_oracle", "goal_hit_rate_prob", VARIANT_LABELS["walls_oracle"]),
    ("layout_oracle", "goal_hit_rate_prob", VARIANT_LABELS["layout_oracle"]),
)


def goals(ctx: Context) -> Table:
    """Goal hits per goal category: an overall rate hides which goals a method finds (on the
    shipped models, PLMD finds TVs where the one-shot net finds plants)."""
    run = ctx.evaluation("plmd")
    categories = sorted(run.aggregate.get("plmd", {}).get("goal_hits_by_category") or {}) if run else []
    columns = [Column(c, c, (), "rate", 3) for c in categories] + [Column("all", "all goals", (), "rate", 3)]
    table = Table("goals", "Goal hits per goal category (the README's goal table)",
                  "Held-out val pairs of the evaluation table; a hit: the method's goal place lies within 1 m of a "
                  "hidden goal of that category; n: that category's goal trials.",
                  ("method",), columns)
    for variant, metric, label in GOAL_ROWS:
        cells = {c: ctx.eval_cell(variant, metric, rate=True, category=c) for c in categories}
        cells["all"] = ctx.eval_cell(variant, metric, rate=True)
        table.rows.append(Row((label,), cells))
    return table
