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
    "plmd": "PLMD",
    "plmd_mode": "PLMD, posterior mode",
}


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
