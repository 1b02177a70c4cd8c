"""Efficiency: FLOPs and time per completion (paper A.7, Table 4) and PLMD's share of navigation
time (A.8), from benchmark.json files and navigation records.

benchmark.json is the JSON a benchmarks/*.py script prints, saved in a folder under --runs:
completion entries are those of benchmarks/complete.py (keys gflops_per_step, ...), navigation
entries carry episodes_per_min (see docs/report/README.md for both shapes).
"""

from __future__ import annotations

from plmd_cli.report.cells import Cell, Column, Row, Source, Table
from plmd_cli.report.select import Context
from plmd_cli.report.specs import STRATEGY_LABELS, TASK_LABELS, TASKS, AssistSpec, BenchNeed, NavSpec

# The paper's accounting (A.7): one completion of T steps every 50 navigation steps.
COMPLETION_EVERY = 50


def _completion_entries(ctx: Context) -> dict:
    """{(variant, arch, resolution, device): (entry, bench run)}; the first file (by path) wins."""
    out: dict = {}
    for run in sorted(ctx.records.bench, key=lambda b: b.rel):
        for e in run.completion:
            key = (str(e.get("variant", "plmd")), str(e.get("arch", "?")), int(e.get("resolution", 0) or 0),
                   str(e.get("device", "?")))
            out.setdefault(key, (e, run))
    return out


def _num(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def flops(ctx: Context) -> Table:
    T = ctx.default_model.T
    columns = [Column("params", "Parameters (M)", (), "mean", 2), Column("gflops_step", "GFLOPs / step", (), "mean", 2),
               Column("gflops_completion", f"GFLOPs / completion (T={T})", (), "mean", 1),
               Column("gflops_nav", f"GFLOPs / nav step (1 per {COMPLETION_EVERY})", (), "mean", 2),
               Column("seconds", f"s / completion (T={T})", (), "seconds", 2)]
    table = Table("efficiency", "Computational efficiency (FLOPs, paper Table 4)",
                  "Both networks' Conv2d and Linear multiply-accumulates x 2 per lockstep step (benchmarks/complete.py); "
                  f"per nav step as the paper counts it: one T-step completion every {COMPLETION_EVERY} steps.",
                  ("Model", "Architecture", "Device"), columns)
    entries = _completion_entries(ctx)
    arch, res = ctx.default_arch
    wanted = [(ctx.default_model.variant, arch, res), ("plmd", "paper", 256)]
    keys = list(entries)
    for v, a, r in wanted:  # the rows benchmarks/complete.py writes by default, planned when missing
        if not any(k[:3] == (v, a, r) for k in keys):
            keys.append((v, a, r, None))
    for key in keys:
        if key not in entries:
            need = BenchNeed("complete")
            table.rows.append(Row((key[0], f"{key[1]} @ {key[2]} px", "--"), {c.key: Cell(need=need) for c in columns}))
            continue
        e, run = entries[key]
        src = Source("bench", run.rel, machine=run.machine, device=key[3])
        params = e.get("parameters") or {}
        n_params = sum(v for v in params.values() if isinstance(v, (int, float))) / 1e6 if params else None
        per_step = _num(e.get("gflops_per_step"))
        per_completion = _num((e.get("gflops_per_completion") or {}).get(str(T)))
        if per_completion is None and per_step is not None:
            per_completion = per_step * T
        latency = (e.get("latency_per_completion") or {}).get(str(T)) or {}
        seconds = _num(latency.get("median_s"))

        def cell(v):
            return Cell(value=v, source=src) if v is not None else Cell()

        table.rows.append(Row((key[0], f"{key[1]} @ {key[2]} px", key[3]), {
            "params": cell(n_params), "gflops_step": cell(per_step), "gflops_completion": cell(per_completion),
            "gflops_nav": cell(per_completion / COMPLETION_EVERY if per_completion is not None else None),
            "seconds": cell(seconds)}))
    return table


def _nav_bench(ctx: Context, task: str, strategy: str, plmd: bool) -> tuple[dict, object] | None:
    for run in sorted(ctx.records.bench, key=lambda b: b.rel):
        for e in run.navigation:
            if (str(e.get("task", "")).lower() == task and e.get("strategy", strategy) == strategy
                    and bool(e.get("plmd")) == plmd):
                return e, run
    return None


def time_share(ctx: Context) -> Table:
    columns = [Column("plmd_s", "PLMD inference time (s)", (), "seconds", 1),
               Column("wall_s", "Total time (s)", (), "seconds", 1),
               Column("epm_base", "episodes / min w/o PLMD", (), "mean", 2),
               Column("epm_plmd", "episodes / min with PLMD", (), "mean", 2),
               Column("share", "PLMD share (benchmark)", (), "mean", 3)]
    table = Table("efficiency-time", "Computational time trade-offs (paper A.8)",
                  "Per episode with the base strategy + PLMD (default checkpoint and schedule): mean PLMD time (its share "
                  "of the wall time) and mean total time from navigation records; episodes per minute and PLMD's share "
                  "from the navigation benchmark.", ("Task", "Strategy"), columns)
    for task in TASKS:
        strategy = ctx.base(task)
        got = ctx.nav_cells(NavSpec(task, strategy, AssistSpec(model=ctx.default_model)))
        cells = {"plmd_s": got["plmd_s"], "wall_s": got["wall_s"]}
        for key, plmd in (("epm_base", False), ("epm_plmd", True)):
            found = _nav_bench(ctx, task, strategy, plmd)
            if found:
                entry, run = found
                n = entry.get("episodes")
                cells[key] = Cell(value=_num(entry["episodes_per_min"]), n=n if isinstance(n, int) else None,
                                  source=Source("bench", run.rel, task, machine=run.machine))
            else:
                cells[key] = Cell(need=BenchNeed("navigate"))
            if plmd:
                share = _num(found[0].get("plmd_share")) if found else None
                cells["share"] = Cell(value=share, source=cells[key].source) if share is not None else Cell(
                    need=None if found else BenchNeed("navigate"))
        table.rows.append(Row((TASK_LABELS[task], STRATEGY_LABELS.get(strategy, strategy)), cells))
    return table
