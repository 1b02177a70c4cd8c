"""`plmd report variants`: every model against the reference (--checkpoint), pair by pair.

The paired differences behind Tables 2 and 3 when the variants are trained at one budget (issue
33, scripts/variant_queue.py): a table cell says how a model scores, this says whether it differs
from the reference by more than the noise of the pairs both saw.

Maps: the evaluation records of the dataset the reference was evaluated on, on the pairs all of
them scored. Per model: its sample's PSNR on the whole map (Tables 2 and 3's PSNR), its posterior
mode's PSNR on the unknown cells, mIoU and goal hits from the probabilities, each paired with the
reference pair by pair (goal trial by goal trial) with a 95 % bootstrap over houses.

Navigation: each plug-in run whose model is not the reference is paired by episode with the
reference's run of the same task, episodes, strategy and plug-in settings; a run of the reference
itself with other settings (no clustering, image replacement: Table 3's plug-in rows) is paired
with the reference's run at the default settings. dSR and dSPL with a 95 % bootstrap over episodes
and the exact McNemar p of SR.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from plmd_cli.report.cells import Cell, Column, Row, Source, Table
from plmd_cli.report.specs import STRATEGY_LABELS, TASK_LABELS, TASKS, ModelSpec, mark_psnr
from plmd_cli.report.tables.gain import _paired as _paired_runs, _plain, default_plugin, plugin_label
from plmd_cli.report.tables.transfer import _diff_cell, _load, _paired, _trials

MAP_METRICS = (  # (column key, record variant, metric, header, digits)
    ("psnr_full", "plmd", "psnr_full", "PSNR whole map (sample)", 2),
    ("psnr", "plmd_mode", "psnr", "PSNR unknown (mode)", 2),
    ("miou", "plmd_mode", "semantic_miou", "mIoU (mode)", 3),
)


def model_label(model, default_sha: str | None) -> str:
    spec = ModelSpec(model.variant or "?", model.fusion or "spade", int(model.T or 100))
    ref = ", reference" if model.sha256 == default_sha else ""
    return f"{spec.label()} ({Path(model.path or '?').name}{ref})"


def variants(ctx) -> list[Table]:
    return [_maps(ctx), _navigation(ctx)]


# ---- map quality ------------------------------------------------------------------------------
def _map_columns() -> list[Column]:
    cols = [Column("pairs", "pairs", (), "count", 0)]
    for key, _, _, header, digits in MAP_METRICS:
        cols += [Column(key, header, (), "mean", digits), Column("d_" + key, "vs reference", ("paired",), "diff", digits)]
    return cols + [Column("hit", "goal hit (prob.)", (), "mean", 3), Column("d_hit", "vs reference", ("paired",), "diff", 3)]


def _maps(ctx) -> Table:
    table = Table("variants", "Every model against the reference on the same pairs",
                  "The evaluation records of the reference's dataset, on the pairs all of them scored; each metric "
                  "paired with the reference's pair by pair (goal hits trial by trial), 95 % bootstrap over houses.",
                  ("set", "model"), _map_columns(), name_labels=2)
    root = ctx.records.root
    groups: dict[tuple[str, str], list] = defaultdict(list)
    docs = {}
    for run in ctx.records.evals:
        model = run.models.get("plmd")
        if run.split != "val" or model is None:
            continue
        doc = docs[run.rel] = _load(root, run.rel)
        data = (doc.get("dataset") or {}).get("root") or (doc.get("config") or {}).get("data") or "?"
        groups[(str(data), (doc.get("provenance") or {}).get("dataset_manifest_sha256", ""))].append(run)
    for (data, _), runs in sorted(groups.items()):
        reference = next((r for r in runs if r.models["plmd"].sha256 == ctx.default_sha), None)
        if reference is None:
            continue
        seen, models = set(), []
        for run in [reference] + sorted(runs, key=lambda r: r.rel):  # one record per model
            if run.models["plmd"].sha256 not in seen:
                seen.add(run.models["plmd"].sha256)
                models.append(run)
        per = {r.rel: {p["id"]: p for p in docs[r.rel].get("records") or []} for r in models}
        ids = sorted(set.intersection(*(set(p) for p in per.values())))
        if not ids:
            continue
        house = {i: per[reference.rel][i]["scene"] for i in ids}
        name = f"{data} ({len(set(house.values()))} houses)"
        for k, run in enumerate(models):
            cells = _map_cells(per[run.rel], per[reference.rel], ids, house, Source("eval", run.rel), k > 0)
            for key in ("psnr_full", "d_psnr_full", "psnr", "d_psnr"):
                if key in cells:
                    cells[key] = mark_psnr(cells[key], run.models["plmd"].variant)
            table.rows.append(Row((name, model_label(run.models["plmd"], ctx.default_sha)), cells, rule=k == 0))
    if not table.rows:
        table.notes.append("no evaluation record of the reference model (--checkpoint) yet.")
    return table


def _value(pair: dict, variant: str, metric: str):
    return ((pair.get("variants") or {}).get(variant) or {}).get(metric)


def _map_cells(mine: dict, ref: dict, ids: list[str], house: dict, src: Source, paired: bool) -> dict[str, Cell]:
    cells = {"pairs": Cell(len(ids), source=src)}
    for key, variant, metric, _, _ in MAP_METRICS:
        vals = [_value(mine[i], variant, metric) for i in ids]
        got = [v for v in vals if v is not None]
        if got:
            cells[key] = Cell(float(np.mean(got)), len(got), source=src)
        if paired:
            diffs = [(v - _value(ref[i], variant, metric), house[i]) for v, i in zip(vals, ids)
                     if v is not None and _value(ref[i], variant, metric) is not None]
            cells["d_" + key] = _diff_cell(*_paired(diffs), src) if diffs else Cell()
    hits = [(_trials(mine[i]["variants"].get("plmd_mode") or {}, "goal_hits_prob"),
             _trials(ref[i]["variants"].get("plmd_mode") or {}, "goal_hits_prob"), house[i]) for i in ids]
    flat = [v for a, _, _ in hits for v in a.values()]
    if flat:
        cells["hit"] = Cell(float(np.mean(flat)), len(flat), source=src)
    if paired:
        diffs = [(a[c] - b[c], h) for a, b, h in hits for c in a if c in b]
        cells["d_hit"] = _diff_cell(*_paired(diffs), src) if diffs else Cell()
    return cells


# ---- navigation -------------------------------------------------------------------------------
def _schedule(assist) -> tuple:
    """The settings a model row and its reference must share (all but Table 3's plug-in ablations)."""
    return (assist.diffuse, assist.steps, assist.samples, assist.weights, assist.goal, assist.belief)


def _settings(assist) -> tuple:
    return _schedule(assist) + (assist.clustering, assist.image_replacement)


def _nav_columns() -> list[Column]:
    return [Column("sr", "SR", (), "rate"), Column("spl", "SPL", ()),
            Column("dsr", "dSR", ("vs reference",), "diff"), Column("dspl", "dSPL", ("vs reference",), "diff"),
            Column("p", "McNemar p", ("vs reference",), "mean", 3)]


def _navigation(ctx) -> Table:
    table = Table("variants-navigation", "Every model's plug-in against the reference's on the same episodes",
                  "Each plug-in run paired by episode id with the reference model's run of the same task, episodes, "
                  "strategy and settings (the reference's own plug-in ablations: with its default settings); 95 % "
                  "bootstrap over episodes and the exact McNemar p of SR.",
                  ("episodes", "model"), _nav_columns(), name_labels=2)
    groups: dict[tuple, list] = defaultdict(list)
    for run in ctx.records.nav:
        if run.assist is not None and run.assist.belief != "uniform":
            groups[(run.task, run.episodes_sha256 or run.rel, run.strategy)].append(run)
    for key in sorted(groups, key=lambda k: (TASKS.index(k[0]) if k[0] in TASKS else 9, k[1], k[2])):
        runs = sorted(groups[key], key=lambda r: r.rel)
        refs = [r for r in runs if r.assist.model.sha256 == ctx.default_sha]
        if not refs:
            continue
        task, _, strategy = key
        name = f"{TASK_LABELS.get(task, task)} {STRATEGY_LABELS.get(strategy, strategy)} ({len(refs[0].episodes)} ep.)"
        paired: dict[str, list] = defaultdict(list)  # base run -> the runs compared with it
        for run in runs:
            base = _reference_for(run, refs)
            if base is not None:
                paired[base.rel].append(run)
        for k, base in enumerate(r for r in refs if r.rel in paired):
            table.rows.append(Row((name, _nav_label(base, ctx.default_sha)), _plain(base), rule=k == 0))
            for run in paired[base.rel]:
                table.rows.append(Row((name, "  " + _nav_label(run, ctx.default_sha)), _paired_runs(run, base, None)))
    if not table.rows:
        table.notes.append("no plug-in run of the reference model (--checkpoint) yet.")
    return table


def _nav_label(run, default_sha: str | None) -> str:
    """gain's plug-in label (model, belief, goal rule, settings), the reference named as such."""
    label = plugin_label(run, default_sha).removeprefix("+ ")
    return label + (" [reference]" if run.assist.model.sha256 == default_sha else "")


def _reference_for(run, refs: list):
    """The reference run `run` is compared with, or None when `run` is itself a reference row."""
    same = [r for r in refs if r is not run and _settings(r.assist) == _settings(run.assist)]
    if run.assist.model.sha256 not in {r.assist.model.sha256 for r in refs}:
        return same[0] if same else None
    if default_plugin(run.assist):
        return None
    plain = [r for r in refs if default_plugin(r.assist) and _schedule(r.assist) == _schedule(run.assist)]
    return plain[0] if plain else None
