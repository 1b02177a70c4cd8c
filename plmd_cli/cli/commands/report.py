"""`plmd report TABLE`: the paper's tables and figures from the records under runs/."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from plmd_cli.cli.output import JsonOpt, SeedOpt, console, emit
from plmd_cli.core.errors import PlmdError

FORMAT_HELP = "rich (terminal) | markdown | latex | csv | json."
# Spelled out so that `plmd --help` need not import the report package (a test keeps it in step).
TABLE_NAMES = ("main", "diffusion", "ablations", "frequency", "cluster-weights", "steps", "network", "memorization",
               "quality", "goals", "efficiency", "gain", "transfer", "variants", "all")


def _strategies(text: str | None) -> tuple[tuple[str, str], ...]:
    """'on=fbe,mron=mcoconav' -> (("on", "fbe"), ("mron", "mcoconav")); a bare name sets every task."""
    from plmd_cli.report.specs import TASKS

    if not text:
        return ()
    out = []
    for part in (p.strip() for p in text.split(",") if p.strip()):
        if "=" in part:
            task, name = (x.strip() for x in part.split("=", 1))
            out.append((task.lower(), name))
        else:
            out += [(t, part) for t in TASKS]
    return tuple(out)


def _kinds(text: str | None) -> tuple[str, ...]:
    from plmd_cli.report.plan import KINDS

    kinds = tuple(k.strip() for k in (text or "").split(",") if k.strip())
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise PlmdError(f"--only {', '.join(bad)}: choose from {', '.join(KINDS)}.")
    return kinds


def _write(text: str, out: Path | None) -> None:
    if out is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        from plmd_cli.core.io import atomic_write_text

        atomic_write_text(out, text)
        console.print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    @app.command("report")
    def report_cmd(
        table: Annotated[str, typer.Argument(help="Which table: " + " | ".join(TABLE_NAMES) + ".")],
        runs: Annotated[Path, typer.Option("--runs", help="Folder of run records (searched at any depth).")] = Path("runs"),
        fmt: Annotated[str, typer.Option("--format", "-f", help=FORMAT_HELP)] = "rich",
        out: Annotated[Optional[Path], typer.Option("--out", help="Write the table (or the plan) to this file instead of stdout.")] = None,
        plot: Annotated[Optional[Path], typer.Option("--plot", help="Also draw the table as a PNG: frequency (Figure 5), quality (bars per metric), goals (a heat map); with all, one PNG per figure, named PATH-<table>.")] = None,
        plan: Annotated[bool, typer.Option("--plan", help="Print the plmd commands that would fill the missing cells.")] = False,
        run: Annotated[bool, typer.Option("--run", help="Run those commands (resumable), then print the table.")] = False,
        episodes: Annotated[int, typer.Option("--episodes", min=1, help="Episodes per planned navigation run.")] = 50,
        pairs: Annotated[Optional[int], typer.Option("--pairs", min=1, help="Planned evaluations score only the first N val pairs.")] = None,
        checkpoint: Annotated[Optional[Path], typer.Option("--checkpoint", help="The default PLMD checkpoint (default: the shipped one or $PLMD_CHECKPOINT).")] = None,
        data: Annotated[Optional[Path], typer.Option("--data", help="Dataset for planned train / evaluate (default: the checkpoint's training data).")] = None,
        strategy: Annotated[Optional[str], typer.Option("--strategy", help="Base strategy per task, e.g. on=fbe,mron=mcoconav (default on=prior, iin=iin, mron=mcoconav).")] = None,
        task: Annotated[Optional[str], typer.Option("--task", help="Task of the single-task tables (diffusion, cluster-weights, steps, network).")] = None,
        only: Annotated[Optional[str], typer.Option("--only", help="--plan / --run only these kinds: train, evaluate, benchmark, navigate.")] = None,
        seed: SeedOpt = 0,
        json_output: JsonOpt = False,
    ) -> None:
        """Rebuild the paper's tables from navigate / evaluate / benchmark records; --plan lists what is missing."""
        from plmd_cli.cli.commands import COMMAND_MODULES
        from plmd_cli.diffusion.config import check_choice
        from plmd_cli.report.build import ReportConfig, build_report
        from plmd_cli.report.plan import make_plan, render_plan, run_plan
        from plmd_cli.report.render import FORMATS, render, rich_tables

        fmt = "json" if json_output else fmt
        check_choice("format", fmt, FORMATS)
        if plan and run:
            raise PlmdError("give --plan (print the commands) or --run (run them), not both.")
        cfg = ReportConfig(runs=str(runs), checkpoint=str(checkpoint) if checkpoint else None,
                           data=str(data) if data else None, episodes=episodes, pairs=pairs,
                           strategies=_strategies(strategy), task=task.lower() if task else None, seed=seed)
        kinds = _kinds(only)
        report = build_report(table, cfg)
        if plot is not None:
            from plmd_cli.report.plot import FIGURES

            if not any(t.name in FIGURES for t in report.tables):
                raise PlmdError(f"--plot draws the {', '.join(FIGURES)} tables (or all), not {table}.")

        if plan or run:
            planner = make_plan(report, cfg, set(COMMAND_MODULES), kinds)
            if plan:
                if fmt == "json":
                    emit({"jobs": [j.to_dict() for j in planner.jobs], "notes": planner.notes}, True)
                else:
                    _write(render_plan(planner, f"plmd report {table}"), out)
                return
            run_plan(planner, log=lambda line: console.print(line, soft_wrap=True, markup=False))
            report = build_report(table, cfg)  # the records the commands just wrote

        from rich.markup import escape

        for w in report.warnings:
            console.print(f"[yellow]warning:[/] {escape(w)}", soft_wrap=True)
        for n in report.notes:
            console.print(f"note: {n}", soft_wrap=True, markup=False)
        record_warnings = report.records.warnings
        if fmt == "rich" and out is None:
            from rich.console import Console

            # Piped rich output gets a wide page rather than the 80 columns rich assumes off a terminal.
            stdout = Console(highlight=False, width=None if sys.stdout.isatty() else 200)
            for r in rich_tables(report.tables):
                stdout.print(r)
        else:
            _write(render(report.tables, fmt, record_warnings, report.notes), out)
        if plot is not None:
            from plmd_cli.report.plot import write_plots

            for path in write_plots(report.tables, plot):
                console.print(f"wrote {path}")
