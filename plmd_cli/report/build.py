"""`plmd report` as a Python call: records in, paper-layout tables (with warnings and notes) out."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from plmd_cli.core.errors import PlmdError
from plmd_cli.diffusion.checkpoint import read_checkpoint_config
from plmd_cli.diffusion.config import DEFAULT_CHECKPOINT, default_checkpoint_dir
from plmd_cli.report.cells import Table
from plmd_cli.report.checks import provenance_warnings
from plmd_cli.report.records import MARK_TEXT, Records, load_records
from plmd_cli.report.select import Context
from plmd_cli.report.specs import BASE_STRATEGIES, CATEGORIES_ONLY_NOTE, MARK_CATEGORIES_ONLY, TASKS, ModelSpec
from plmd_cli.report.tables import TABLES, build_tables
from plmd_cli.report.tables.nav import MARK_SAMPLED

ALL = "all"
MARK_NOTES = {**MARK_TEXT, MARK_SAMPLED: "the default model sampled with T steps, not a model trained with T",
              MARK_CATEGORIES_ONLY: CATEGORIES_ONLY_NOTE}


@dataclass(frozen=True)
class ReportConfig:
    runs: str = "runs"
    checkpoint: str | None = None  # the default PLMD model; None: $PLMD_CHECKPOINT or the shipped one
    data: str | None = None  # dataset that planned train / evaluate use; None: the checkpoint's training data
    episodes: int = 50  # planned navigation runs
    pairs: int | None = None  # planned evaluations: --limit (None: every val pair)
    strategies: tuple[tuple[str, str], ...] = ()  # (task, strategy) overrides of BASE_STRATEGIES
    task: str | None = None  # the task of single-task tables (diffusion, cluster-weights, steps, network)
    seed: int = 0

    def base_strategies(self) -> dict[str, str]:
        from plmd_cli.nav.strategies import check_strategy

        out = dict(BASE_STRATEGIES)
        for task, strategy in self.strategies:
            if task not in TASKS:
                raise PlmdError(f"--strategy names task '{task}'; tasks are {', '.join(TASKS)}.")
            check_strategy(strategy, task)  # one sentence for a strategy navigate cannot run on that task
            out[task] = strategy
        return out


@dataclass(frozen=True)
class DefaultModel:
    path: Path
    spec: ModelSpec
    sha256: str | None
    config: dict | None  # the checkpoint's config.json (training budget for --plan), None when missing
    arch: tuple[str, int]


def default_model(cfg: ReportConfig) -> DefaultModel:
    try:
        path = Path(cfg.checkpoint) if cfg.checkpoint else default_checkpoint_dir()
    except PlmdError:  # found nowhere: the report still builds, noting the model it would use
        path = Path("checkpoints") / DEFAULT_CHECKPOINT
    try:
        ck = read_checkpoint_config(path)
    except PlmdError:
        if cfg.checkpoint:
            raise
        return DefaultModel(path, ModelSpec(), None, None, ("small", 128))  # noted by the caller
    m = ck.get("model", {})
    spec = ModelSpec(m.get("variant", "plmd"), m.get("fusion", "spade"), int(m.get("T", 100)))
    return DefaultModel(path, spec, ck.get("files", {}).get("model.safetensors"), ck,
                        (str(m.get("arch", "small")), int(m.get("resolution", ck.get("resolution", 128)))))


@dataclass
class Report:
    tables: list[Table]
    records: Records
    context: Context
    default: DefaultModel
    warnings: list[str] = field(default_factory=list)  # skipped records and mixed provenance
    notes: list[str] = field(default_factory=list)


def table_names(name: str) -> list[str]:
    if name == ALL:
        return list(TABLES)
    if name not in TABLES:
        raise PlmdError(f"unknown table '{name}'; choose one of {', '.join(TABLES)} or {ALL}.")
    return [name]


def build_report(name: str, cfg: ReportConfig, cwd: str | Path | None = None) -> Report:
    names = table_names(name)
    if cfg.task is not None and cfg.task not in TASKS:
        raise PlmdError(f"--task must be one of {', '.join(TASKS)}, got '{cfg.task}'.")
    records = load_records(cfg.runs, cwd)
    dm = default_model(cfg)
    ctx = Context(records, dm.spec, dm.sha256, cfg.base_strategies(), dm.arch)
    tables = [t for n in names for t in build_tables(n, ctx, cfg.task)]
    report = Report(tables, records, ctx, dm, list(records.warnings), list(records.notes))
    if dm.config is None:
        report.notes.append(f"the default checkpoint {dm.path} is missing; PLMD cells match any {dm.spec.label()} model "
                            "(pass --checkpoint to pin one).")
    for t in tables:
        t.warnings = provenance_warnings(t, dm.spec.label(), dm.sha256)
        report.warnings += t.warnings
        marks = sorted({m for _, _, c in t.cells() for m in c.marks})
        t.notes += [f"{m} {MARK_NOTES.get(m, m)}." for m in marks]
        partial = sorted({c.source.rel for _, _, c in t.cells() if c.partial and c.source})
        if partial:
            runs = {r.rel: r for r in records.nav}
            done = [f"{rel} {sum(len(runs[x].episodes) for x in rel.split('+') if x in runs)} of "
                    f"{max((runs[x].num_episodes or 0) for x in rel.split('+') if x in runs)}" for rel in partial]
            t.notes.append(f"n=...*: from an unfinished run ({', '.join(done)} episodes); --plan finishes it.")
    report.notes += list(dict.fromkeys(ctx.choice_notes))
    return report
