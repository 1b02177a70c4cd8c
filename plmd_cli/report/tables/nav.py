"""The navigation tables: Table 1 (main), 2 (diffusion), 3 (ablations), Figure 5 (frequency), and
the appendix tables of cluster weights, diffusion steps T and fusion networks.

Each builder states the paper's layout (rows, columns) and, per cell, the spec that answers it. A
cell the paper shows as "--" (nothing run) is built with planned=False, so it stays "--" without
entering --plan unless a record for it exists.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.checkpoint import read_checkpoint_config, training_budget
from plmd_cli.report.cells import Column, Row, Table
from plmd_cli.report.select import Context
from plmd_cli.report.specs import (
    GLOBAL_STEP,
    STRATEGY_LABELS,
    TASK_LABELS,
    TASKS,
    AssistSpec,
    ModelSpec,
    NavSpec,
    mark_psnr,
    weights_key,
    weights_label,
)

# Planned main-table cells: issue 12's measured table (fbe and prior on ON, iin on IIN, mcoconav
# on MRON, each with and without PLMD, and the GT-label-map upper bound on every task).
MAIN_STRATEGIES = ("fbe", "prior", "iin", "mcoconav")
MAIN_PLANNED = {("fbe", "on"), ("prior", "on"), ("iin", "iin"), ("mcoconav", "mron")}
ORACLE = "oracle-map"
# Figure 5's sweep in environment steps: start at 50 / 100 / 200, repeat every start or start / 2.
FREQUENCY_SWEEP = ((50, 50), (50, 25), (100, 100), (100, 50), (200, 200), (200, 100))
CLUSTER_WEIGHTS = ((0.5, 0.4, 0.1), (0.7, 0.2, 0.1), (0.2, 0.7, 0.1), (0.1, 0.2, 0.7), (0.33, 0.33, 0.34))
STEP_VALUES = (200, 150, 100, 75, 50, 25)
FUSIONS = (("cnn", "CNN Fusion"), ("attention", "Attention Fusion"), ("spade", "SPADE"))
PSNR = "psnr_full"  # the paper's tables score the whole map (Table 5 alone: the unknown region)
MARK_SAMPLED = "\u00a7"  # section sign: the default model sampled with fewer steps, not a model trained with T


def sr_spl(groups: tuple[str, ...], prefix: str) -> list[Column]:
    return [Column(f"{prefix}sr", "SR", groups, "rate"), Column(f"{prefix}spl", "SPL", groups)]


def assist(ctx: Context, **changes) -> AssistSpec:
    return replace(AssistSpec(model=ctx.default_model), **changes)


def main(ctx: Context) -> Table:
    all_sets = ctx.scene_sets()
    many = len(all_sets) > 1
    columns, where = [], []  # where: (prefix, task, scene set filter)
    for task in TASKS:
        for k, scene_set in enumerate(ctx.scene_sets(task) or [None]):
            groups = (TASK_LABELS[task], str(scene_set)) if many else (TASK_LABELS[task],)
            prefix = f"{task}{k}_"
            columns += sr_spl(groups, prefix)
            where.append((prefix, task, scene_set if many else None))
    table = Table("main", "Table 1: navigation success with and without PLMD",
                  "SR (95 % Wilson interval) and SPL per task; \"--\": not run. Rows: the strategies of "
                  "issue 12 alone and with the PLMD plug-in (default checkpoint and schedule).",
                  ("Method", "Training"), columns, scene_set_columns=True, name_labels=1)
    seen = {r.strategy for r in ctx.records.nav}
    strategies = list(MAIN_STRATEGIES) + sorted(seen - set(MAIN_STRATEGIES) - {ORACLE})

    def row(strategy: str, plmd: bool, labels: tuple[str, str], rule: bool = False) -> Row:
        cells = {}
        for prefix, task, scene_set in where:
            spec = NavSpec(task, strategy, assist(ctx) if plmd else None)
            planned = (strategy, task) in MAIN_PLANNED or (strategy == ORACLE and not plmd)
            got = ctx.nav_cells(spec, planned, scene_set)
            cells[prefix + "sr"], cells[prefix + "spl"] = got["sr"], got["spl"]
        return Row(labels, cells, rule)

    for i, s in enumerate(strategies):
        name = STRATEGY_LABELS.get(s, s)
        table.rows.append(row(s, False, (name, "none"), rule=i > 0))
        table.rows.append(row(s, True, (f"{name} + PLMD", "SSL")))
    table.rows.append(row(ORACLE, False, (STRATEGY_LABELS[ORACLE], "oracle"), rule=True))
    return table


def _with_psnr(ctx: Context, task: str, spec: NavSpec, model: ModelSpec, prefix: str, planned: bool = True) -> dict:
    got = ctx.nav_cells(spec, planned)
    return {prefix + "sr": got["sr"], prefix + "spl": got["spl"],
            prefix + "psnr": mark_psnr(ctx.eval_cell("plmd", PSNR, model), model.variant)}


def _checkpoint_config(ctx: Context, sha: str) -> dict | None:
    """The config.json of the checkpoint with these weights: a folder under the runs folder, else
    the folder a record names (tried as records.py anchors it), if it still holds them."""
    for ident in ctx.records.checkpoints.values():
        if ident.get("checkpoint_sha256") == sha:
            return ident["config"]
    root = ctx.records.root
    paths = [r.assist.model.path for r in ctx.records.nav if r.assist and r.assist.model.sha256 == sha]
    paths += [m.path for e in ctx.records.evals for m in e.models.values() if m.sha256 == sha]
    for path in dict.fromkeys(p for p in paths if p):
        p = Path(path)
        for cand in [p] if p.is_absolute() else [p, root / p, root.parent / p]:
            try:
                cfg = read_checkpoint_config(cand)
            except PlmdError:
                continue
            if cfg.get("files", {}).get("model.safetensors") == sha:
                return cfg
    return None


def budget_note(ctx: Context, table: Table) -> None:
    """Note each model row's training budget (the updates behind each of its networks, from its
    checkpoint's config.json), and whether the rows had the same: only then are they like with
    like. Rows of one checkpoint are named together; nothing is noted below two known budgets."""
    by_sha: dict[str, list[str]] = {}
    for row in table.rows:
        sha = next((c.source.checkpoint for c in row.cells.values() if c.source and c.source.checkpoint), None)
        if sha:
            by_sha.setdefault(sha, []).append(row.labels[0])
    known = []
    for sha, labels in by_sha.items():
        cfg = _checkpoint_config(ctx, sha)
        steps = training_budget(cfg)[0] if cfg else {}
        if steps:
            known.append((" / ".join(labels), steps))
    if len(known) < 2:
        return
    parts = [f"{label} {' + '.join(f'{steps[s]:,}' for s in ('obstacle', 'semantic') if s in steps)}"
             for label, steps in known]
    totals = sorted({sum(steps.values()) for _, steps in known})
    text = ("Training budget (updates of obstacle + semantic network, or of the one network; each checkpoint's "
            "config.json): " + "; ".join(parts))
    if len(totals) == 1:
        text += ": the same for every row."
    else:
        text += (f": unequal ({' vs '.join(f'{t:,}' for t in totals)} updates), so not like with like; "
                 "scripts/variant_queue.py trains every row and a PLMD reference on one budget (docs/report/README.md).")
    table.notes.append(text)


def diffusion(ctx: Context, task: str = "mron") -> Table:
    strategy = ctx.base(task)
    columns = sr_spl((), "") + [Column("psnr", "PSNR", (), "mean", 2)]
    table = Table("diffusion", "Table 2: PLMD against other diffusion models",
                  f"{TASK_LABELS[task]} with {STRATEGY_LABELS.get(strategy, strategy)}; PSNR in dB on the whole "
                  "map (evaluation records of each model's checkpoint).", ("Method",), columns)
    for label, model in (("IR-SDE", replace(ctx.default_model, variant="ir-sde")),
                         ("StrDiffusion", replace(ctx.default_model, variant="strdiffusion")),
                         ("PLMD", ctx.default_model)):
        spec = NavSpec(task, strategy, assist(ctx, model=model))
        table.rows.append(Row((label,), _with_psnr(ctx, task, spec, model, "")))
    budget_note(ctx, table)
    return table


def ablations(ctx: Context) -> Table:
    columns = []
    for task in TASKS:
        columns += sr_spl((TASK_LABELS[task],), f"{task}_") + [Column(f"{task}_psnr", "PSNR", (TASK_LABELS[task],), "mean", 2)]
    table = Table("ablations", "Table 3: ablations of PLMD-assisted navigation",
                  "SR, SPL per task with its base strategy ("
                  + ", ".join(f"{TASK_LABELS[t]}: {ctx.base(t)}" for t in TASKS)
                  + "); PSNR in dB on the whole map, of the row's checkpoint (the same in every task).",
                  ("Condition",), columns)
    d = ctx.default_model
    rows = (("(Diffusion) w/o G_phi", replace(d, variant="ir-sde"), {}),
            ("w/o Obstacle Map", replace(d, variant="no-obstacle"), {}),
            ("w/o Clustering", d, {"clustering": False}),
            ("Image Replacement", d, {"image_replacement": True}),
            ("PLMD", d, {}))
    for label, model, changes in rows:
        cells = {}
        for task in TASKS:
            # The paper did not run image replacement on IIN ("--" in Table 3).
            planned = not (changes.get("image_replacement") and task == "iin")
            spec = NavSpec(task, ctx.base(task), assist(ctx, model=model, **changes))
            cells.update(_with_psnr(ctx, task, spec, model, f"{task}_", planned))
        table.rows.append(Row((label,), cells))
    budget_note(ctx, table)
    return table


def diffuse_label(task: str, start: int, every: int) -> str:
    g = GLOBAL_STEP[task]
    return f"Diffuse@[{start // g},{every // g}]" if start % g == 0 and every % g == 0 else f"Diffuse@[{start},{every}] steps"


def frequency(ctx: Context) -> Table:
    columns = sr_spl((), "") + [Column("steps", "Steps", (), "mean", 1), Column("calls", "PLMD calls", (), "mean", 1)]
    table = Table("frequency", "Figure 5: PLMD execution frequency",
                  "Diffuse@[x,y]: PLMD runs from global step x and every y global steps after (a global step is "
                  + ", ".join(f"{GLOBAL_STEP[t]} steps in {TASK_LABELS[t]}" for t in TASKS)
                  + "); Steps: mean episode length.", ("Task", "Schedule", "Start, every (steps)"), columns, name_labels=2)
    for task in TASKS:
        strategy = ctx.base(task)
        recorded = {r.assist.diffuse for r in ctx.records.nav
                    if r.task == task and r.strategy == strategy and r.assist and r.assist.diffuse}
        sweep = list(FREQUENCY_SWEEP) + sorted(recorded - set(FREQUENCY_SWEEP))
        got = ctx.nav_cells(NavSpec(task, strategy))
        table.rows.append(Row((TASK_LABELS[task], "w/o PLMD", "--"), _freq_cells(got), rule=task != TASKS[0]))
        for start, every in sweep:
            got = ctx.nav_cells(NavSpec(task, strategy, assist(ctx, diffuse=(start, every))))
            table.rows.append(Row((TASK_LABELS[task], diffuse_label(task, start, every), f"{start}, {every}"), _freq_cells(got)))
    return table


def _freq_cells(got: dict) -> dict:
    return {k: got[k] for k in ("sr", "spl", "steps", "calls")}


def cluster_weights(ctx: Context, task: str = "mron") -> Table:
    strategy = ctx.base(task)
    sets = ctx.scene_sets(task) or [None]
    many = len(sets) > 1
    columns = []
    for k, s in enumerate(sets):
        columns += sr_spl((str(s),) if many else (), f"s{k}_")
    table = Table("cluster-weights", "Cluster weight distributions",
                  f"{TASK_LABELS[task]} with {STRATEGY_LABELS.get(strategy, strategy)} + PLMD; weights of cluster "
                  "density / cluster size / distance to the start.", ("Weight Distributions",), columns,
                  scene_set_columns=True)
    recorded = {weights_key(r.assist.weights) for r in ctx.records.nav
                if r.task == task and r.strategy == strategy and r.assist and r.assist.weights}
    weights = [weights_key(w) for w in CLUSTER_WEIGHTS]
    weights += sorted(recorded - set(weights))
    for w in weights:
        cells = {}
        for k, s in enumerate(sets):
            got = ctx.nav_cells(NavSpec(task, strategy, assist(ctx, weights=w)), True, s if many else None)
            cells[f"s{k}_sr"], cells[f"s{k}_spl"] = got["sr"], got["spl"]
        table.rows.append(Row((weights_label(w),), cells))
    return table


def _time_columns(task: str) -> list[Column]:
    t = TASK_LABELS[task]
    return [Column("sr", f"{t} SR", (), "rate"), Column("spl", f"{t} SPL"),
            Column("plmd_s", "PLMD inference time (s)", (), "seconds", 1),
            Column("wall_s", "Total time (s)", (), "seconds", 1)]


def _time_cells(got: dict) -> dict:
    return {k: got[k] for k in ("sr", "spl", "plmd_s", "wall_s")}


def steps(ctx: Context, task: str = "iin") -> Table:
    strategy = ctx.base(task)
    table = Table("steps", "Diffusion steps T",
                  f"{TASK_LABELS[task]} with {STRATEGY_LABELS.get(strategy, strategy)} + PLMD, a checkpoint trained "
                  "with each T and sampled with T steps; times are means per episode (PLMD's share of the "
                  "episode's wall time).",
                  ("T",), _time_columns(task))
    for T in STEP_VALUES:
        # Sampled with T steps as the paper's IR-SDE is: a default model that samples fewer steps
        # by default (default_steps) shows its usual runs in that row, marked, not in its T's row.
        got = ctx.nav_cells(NavSpec(task, strategy, assist(ctx, model=replace(ctx.default_model, T=T), steps=T)))
        if got["sr"].missing and T != ctx.default_model.T:
            # Cheaper stand-in a user may have run: the default model sampled with T steps.
            alt = ctx.nav_cells(NavSpec(task, strategy, assist(ctx, steps=T)), planned=False)
            if not alt["sr"].missing:
                got = {k: replace(c, marks=c.marks + (MARK_SAMPLED,), need=got[k].need) for k, c in alt.items()}
        table.rows.append(Row((str(T),), _time_cells(got)))
    table.rows.append(Row(("0 (No PLMD)",), _time_cells(ctx.nav_cells(NavSpec(task, strategy)))))
    return table


def network(ctx: Context, task: str = "iin") -> Table:
    strategy = ctx.base(task)
    table = Table("network", "Network design choices (obstacle fusion)",
                  f"{TASK_LABELS[task]} with {STRATEGY_LABELS.get(strategy, strategy)} + PLMD; the semantic network "
                  "takes the obstacle chain's state through each fusion; times are means per episode.",
                  ("Component",), _time_columns(task))
    for fusion, label in FUSIONS:
        model = replace(ctx.default_model, fusion=fusion)
        table.rows.append(Row((label,), _time_cells(ctx.nav_cells(NavSpec(task, strategy, assist(ctx, model=model))))))
    budget_note(ctx, table)
    return table

