"""`--plan` / `--run`: the exact commands that would fill a report's missing cells.

Every missing (or unfinished) cell carries a need (specs.NavNeed / EvalNeed / BenchNeed); this
module turns needs into commands, deduplicated and ordered so that a command only runs after what
it uses exists: train (the ablation checkpoints), evaluate, benchmarks, navigate. Runs are
resumable because the commands are: navigate and evaluate skip finished episodes and pairs, and a
training command is planned from the checkpoint folder's own state (--resume where a stage began).

Training budget: every ablation checkpoint gets the default checkpoint's recipe and steps, read
from its config.json `training` section (data, net size, head, batch, learning rate, supervision,
...). A variant with two networks trains both stages for as many steps as the default's stages; a
variant with one network (ir-sde, no-obstacle) trains it for the default's two stages together, so
every variant gets the same number of updates. The shipped default took ~5.4 h of this project's
CPU (a fine-tune and an anneal on top of its first run); scripts/variant_queue.py trains every row
and a PLMD reference on one reduced budget instead, and `plmd report ... --checkpoint` that
reference makes it the default whose budget a plan copies. Evaluations score the first folder of a
comma-separated --data (plmd evaluate reads one dataset; the default's first holds its val houses).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_bytes
from plmd_cli.diffusion.checkpoint import training_budget
from plmd_cli.diffusion.config import TrainConfig
from plmd_cli.nav.plugin_options import DEFAULT_BELIEF, DEFAULT_GOAL, PAPER_BELIEF, PAPER_GOAL, default_diffuse
from plmd_cli.report.specs import DEFAULT_DIFFUSE, DEFAULT_WEIGHTS, BenchNeed, EvalNeed, ModelSpec, NavNeed, weights_key

KINDS = ("train", "evaluate", "benchmark", "navigate")
# Recipe settings copied from the default checkpoint's train_config (each a `plmd train` option).
RECIPE = ("arch", "resolution", "batch_size", "lr", "lr_decay", "ema_decay", "supervision", "loss", "loss_weight", "prediction",
          "schedule", "head", "ce_weight", "t_sampling", "guide_state", "precision", "seed", "default_steps")
BENCHMARKS = {"complete": "benchmarks/complete.py", "navigate": "benchmarks/navigate.py"}


@dataclass
class Job:
    kind: str
    argv: list[str]
    stdout: str | None = None  # benchmarks print their JSON: it is saved here
    fills: list[tuple[str, str, str]] = field(default_factory=list)  # (table, row, column) of each cell
    note: str = ""
    available: bool = True
    why_unavailable: str = ""

    def shell(self) -> str:
        cmd = shlex.join(self.argv)
        if self.stdout:
            return f"mkdir -p {shlex.quote(str(Path(self.stdout).parent))} && {cmd} > {shlex.quote(self.stdout)}"
        return cmd

    def to_dict(self) -> dict:
        return {"kind": self.kind, "command": self.argv, "stdout": self.stdout, "shell": self.shell(),
                "fills": [f"{t}: {r} | {c}" for t, r, c in self.fills], "note": self.note, "available": self.available,
                "why_unavailable": self.why_unavailable}


def _flag(key: str) -> str:
    return "--T" if key == "T" else "--" + key.replace("_", "-")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-")[:40] or "set"


class Planner:
    def __init__(self, report, cfg, available: set[str] | None = None, cwd: str | Path | None = None):
        self.report, self.cfg = report, cfg
        self.ctx = report.context
        self.runs = cfg.runs.rstrip("/")
        self.available = available
        self.cwd = Path(cwd) if cwd else Path.cwd()
        self.jobs: list[Job] = []
        self.notes: list[str] = []
        dm = report.default
        self.training = (dm.config or {}).get("training") or {}
        self.data = cfg.data or self.training.get("dataset")
        self.eval_data = str(self.data).split(",")[0] if self.data else None  # evaluate reads one dataset
        if "init_from" in self.training:
            self.notes.append(f"the default checkpoint {dm.path} is a fine-tune (of the weights then at {self.training['init_from']['checkpoint']}): "
                              "planned checkpoints get its whole step budget but the fine-tune's data and settings "
                              "(pass --data to choose the data).")

    # ---- paths ---------------------------------------------------------------------------------

    def _rel(self, path: Path | str) -> str:
        """A path as the user would type it: relative to the working folder when inside it."""
        p = Path(path)
        try:
            return p.resolve().relative_to(self.cwd.resolve()).as_posix() if p.is_absolute() else p.as_posix()
        except ValueError:
            return str(p)

    def _add(self, job: Job, fills: tuple[str, str, str] | None) -> Job:
        for j in self.jobs:
            if j.argv == job.argv and j.stdout == job.stdout:
                job = j
                break
        else:
            self.jobs.append(job)
        if fills and fills not in job.fills:
            job.fills.append(fills)
        return job

    # ---- checkpoints ---------------------------------------------------------------------------

    def checkpoint(self, model: ModelSpec, fills: tuple | None) -> str:
        """The folder of a checkpoint of `model`, planning its training when none exists."""
        dm = self.report.default
        if model == dm.spec:
            if dm.config is None:
                self.notes.append(f"the default checkpoint {dm.path} is missing: pass --checkpoint CKPT.")
            return self._rel(dm.path)
        for rel, ident in sorted(self.report.records.checkpoints.items()):
            m = ident["model"]
            stages = (ident["config"].get("training") or {}).get("stages") or {}
            if model.matches(m.get("variant"), m.get("fusion"), m.get("T")) and stages and all(
                    s.get("done") for s in stages.values()) and rel != self._planned_rel(model):
                return f"{self.runs}/{rel}"
        path = f"{self.runs}/{self._planned_rel(model)}"
        for job in self._train_jobs(model, path):
            self._add(job, fills)
        return path

    def _planned_rel(self, model: ModelSpec) -> str:
        return f"ckpt-{model.name(self.report.default.spec)}"

    def _budget(self) -> tuple[int, int, float]:
        steps, seconds = training_budget(self.report.default.config or {})
        if not steps:
            raise PlmdError(f"{self.report.default.path} records no training stages, so the ablation checkpoints have "
                            "no budget to copy; pass --checkpoint with a checkpoint that plmd train wrote.")
        return steps.get("obstacle", 0), steps.get("semantic", 0), seconds

    def _recipe(self) -> list[str]:
        recorded = dict(self.training.get("train_config") or {})
        # plmd train records the model's settings (arch, head, default_steps, ...) nested under "model"
        nested = recorded.pop("model", None)
        recorded = {**(nested if isinstance(nested, dict) else {}), **recorded}
        defaults = TrainConfig.flat_defaults()
        args = []
        for key in RECIPE:
            if key in recorded and key in defaults and recorded[key] != defaults[key]:
                args += [_flag(key), str(recorded[key])]
        if recorded.get("augment") is False:
            args.append("--no-augment")
        return args

    def _train_jobs(self, model: ModelSpec, path: str) -> list[Job]:
        if not self.data:
            raise PlmdError("no dataset to train the ablation checkpoints on: pass --data DATA (a plmd collect folder).")
        obstacle, semantic, seconds = self._budget()
        base = ["plmd", "train", "--data", str(self.data), "--out", path]
        defaults = TrainConfig.flat_defaults()
        for key in ("variant", "fusion", "T"):
            value = getattr(model, key)
            if value != defaults[key] and not (key == "fusion" and not model.has_guide):
                base += [_flag(key), str(value)]
        state = self._state(path)
        minutes = seconds / 60
        if model.has_guide:
            plan = [("obstacle", obstacle), ("semantic", semantic)]
            budget = (f"budget: {obstacle:,} obstacle + {semantic:,} semantic steps, the default checkpoint's "
                      f"recipe and data ({self._rel(self.report.default.path)}, about {minutes:.0f} min where it trained)")
        else:
            plan = [("semantic", obstacle + semantic)]
            budget = (f"budget: {obstacle + semantic:,} steps of its one network = the default's {obstacle:,} + "
                      f"{semantic:,} (same updates; about {minutes:.0f} min where the default trained)")
        jobs = []
        for stage, steps in plan:
            info = state.get(stage, {})
            if info.get("done") and int(info.get("steps_done", 0)) >= steps:
                continue
            # --resume continues a begun stage; a fresh semantic stage picks up the trained G_phi by itself.
            resume = ["--resume"] if (stage == "obstacle" and state) or int(info.get("steps_done", 0)) > 0 else []
            jobs.append(Job("train", base + ["--stage", stage, "--steps", str(steps)] + self._recipe() + resume,
                            note=budget + (" [resumes]" if resume else "")))
        return jobs

    def _state(self, path: str) -> dict:
        """Stages already trained in `path` ({} when the folder holds no checkpoint yet)."""
        from plmd_cli.diffusion.checkpoint import read_checkpoint_config

        p = Path(path)
        if not (p / "config.json").is_file():
            return {}
        try:
            return dict((read_checkpoint_config(p).get("training") or {}).get("stages") or {}) or {"_": {}}
        except PlmdError:
            return {}

    # ---- jobs per need -------------------------------------------------------------------------

    def add(self, need, fills: tuple[str, str, str]) -> None:
        if isinstance(need, EvalNeed) and need.variant == "oneshot":
            # The learned baseline alone (--variants oneshot): the other rows need not be rescored.
            ckpt = self.checkpoint(need.model, fills)
            argv = ["plmd", "evaluate", "--data", str(self.eval_data or "DATA"), "--oneshot", ckpt, "--variants", "oneshot",
                    "--split", "val", "--out", f"{self.runs}/eval-oneshot"]
            if self.cfg.pairs:
                argv += ["--limit", str(self.cfg.pairs)]
            self._add(Job("evaluate", argv, note="the one-shot baseline on the same val pairs"), fills)
        elif isinstance(need, EvalNeed):
            ckpt = self.checkpoint(need.model, fills)
            argv = ["plmd", "evaluate", "--data", str(self.eval_data or "DATA"), "--checkpoint", ckpt, "--split", "val",
                    "--out", f"{self.runs}/eval-{need.model.name(self.report.default.spec)}"]
            argv += self._eval_settings(need.model)
            if self.cfg.pairs:
                argv += ["--limit", str(self.cfg.pairs)]
            self._add(Job("evaluate", argv, note="also scores every baseline on the same pairs"), fills)
        elif isinstance(need, NavNeed):
            self._add(self._navigate(need, fills), fills)
        elif isinstance(need, BenchNeed):
            script = BENCHMARKS[need.kind]
            job = Job("benchmark", ["python", script], stdout=f"{self.runs}/bench-{need.kind}/benchmark.json",
                      note="prints JSON; OMP_NUM_THREADS and the machine's load change the times")
            if not (self.cwd / script).is_file():
                job.available, job.why_unavailable = False, f"{script} does not exist in this checkout"
            self._add(job, fills)

    def _eval_settings(self, model: ModelSpec) -> list[str]:
        """The default model's evaluation settings (steps, samples, reference), so that a planned
        evaluation scores comparably to what is already there."""
        ref = self.ctx.evaluation("plmd", self.report.default.spec)
        if ref is None or model == self.report.default.spec:
            return []
        args = []
        if ref.steps and ref.steps <= model.T:
            args += ["--steps", str(ref.steps)]
        if ref.samples != 1:
            args += ["--samples", str(ref.samples)]
        if ref.sampler != "sde":
            args += ["--sampler", ref.sampler]
        if ref.reference != "truth":
            args += ["--reference", ref.reference]
        return args

    def _navigate(self, need: NavNeed, fills: tuple) -> Job:
        spec = need.spec
        if need.resume:  # finish the unfinished run(s) exactly as they were started
            jobs = [self._nav_job(list(cmd), need.resume_note) for cmd in need.resume]
            for job in jobs[:-1]:
                self._add(job, fills)
            return jobs[-1]
        name = f"nav-{spec.task}-{spec.strategy}"
        argv = ["plmd", "navigate", "--task", spec.task, "--strategy", spec.strategy]
        if need.episodes_file:
            argv += ["--episodes", need.episodes_file]
            argv += ["--num-episodes", str(need.episodes_count)] if need.episodes_count else []
            if len(self.ctx.scene_sets(spec.task)) > 1:  # one folder per scene set only where there are several
                name += f"-{_slug(str(need.scene_set))}"
        else:
            argv += ["--num-episodes", str(self.cfg.episodes)]
        a = spec.plmd
        if a is not None:
            d = self.report.default.spec
            name += "-plmd" + ("" if a.model == d else f"-{a.model.name(d)}")
            argv += ["--plmd", self.checkpoint(a.model, fills)]
            if tuple(a.diffuse) != default_diffuse(a.belief):
                argv += ["--diffuse", f"{a.diffuse[0]},{a.diffuse[1]}"]
            if tuple(a.diffuse) != DEFAULT_DIFFUSE:
                name += f"-d{a.diffuse[0]}-{a.diffuse[1]}"
            if a.steps is not None:
                argv += ["--diffuse-steps", str(a.steps)]
                name += f"-s{a.steps}"
            if a.samples != 1:
                argv += ["--plmd-samples", str(a.samples)]
            if a.goal != PAPER_GOAL:
                name += f"-{a.goal}"
            if a.belief != PAPER_BELIEF:
                name += f"-{a.belief}"
            if not a.clustering:
                argv.append("--no-clustering")
                name += "-nocluster"
            if a.image_replacement:
                argv.append("--image-replacement")
                name += "-imgrep"
            if weights_key(a.weights) != weights_key(DEFAULT_WEIGHTS):
                argv += ["--weights", ",".join(f"{w:g}" for w in weights_key(a.weights))]
                name += "-w" + "-".join(f"{round(100 * w)}" for w in weights_key(a.weights))
            # navigate's defaults are the product's plug-in; the paper's tables ask for the paper's
            argv += ["--plmd-goal", a.goal] if a.goal != DEFAULT_GOAL else []
            argv += ["--plmd-belief", a.belief] if a.belief != DEFAULT_BELIEF else []
        argv += ["--seed", str(self.cfg.seed), "--out", f"{self.runs}/{name}"]
        return self._nav_job(argv, "")

    def _nav_job(self, argv: list[str], note: str) -> Job:
        job = Job("navigate", argv, note=note)
        if self.available is not None and "navigate" not in self.available:
            job.available, job.why_unavailable = False, "plmd navigate is not in this plmd yet (issue 12)"
        return job


def make_plan(report, cfg, available: set[str] | None = None, only: tuple[str, ...] = (), cwd=None) -> Planner:
    planner = Planner(report, cfg, available, cwd)
    for t in report.tables:
        for row, col, cell in t.cells():
            if cell.need is not None:
                labels = row.labels[: t.name_labels] if t.name_labels else row.labels
                planner.add(cell.need, (t.name, " / ".join(x for x in labels if x), col.title))
    planner.jobs.sort(key=lambda j: KINDS.index(j.kind))  # stable: table order within a kind
    if only:
        planner.jobs = [j for j in planner.jobs if j.kind in only]
    planner.notes = list(dict.fromkeys(planner.notes))
    return planner


def _fills_text(fills: list[tuple[str, str, str]], most: int = 4) -> str:
    """'ablations: w/o Clustering | ON SR, ON SPL; PLMD | IIN SR' (the first `most` rows)."""
    rows: dict = {}
    for t, r, c in fills:
        rows.setdefault((t, r), []).append(c)
    parts, table = [], None
    for (t, r), cols in list(rows.items())[:most]:
        parts.append(("" if t == table else f"{t}: ") + f"{r} | {', '.join(cols)}")
        table = t
    rest = sum(len(c) for c in list(rows.values())[most:])
    return "; ".join(parts) + (f"; and {rest} more" if rest else "")


def render_plan(planner: Planner, header: str) -> str:
    jobs = planner.jobs
    cells = len({f for j in jobs for f in j.fills})
    lines = [f"# {header}: {len(jobs)} command(s) for {cells} missing or unfinished cell(s)"]
    lines += [f"# note: {n}" for n in planner.notes]
    if not jobs:
        lines.append("# nothing to run: every planned cell has its records")
    kind = None
    for j in jobs:
        if j.kind != kind:
            kind = j.kind
            lines += ["", f"# ---- {kind}"]
        lines.append(f"# fills {len(j.fills)}: {_fills_text(j.fills)}")
        if j.note:
            lines.append(f"# {j.note}")
        if not j.available:
            lines.append(f"# not runnable yet: {j.why_unavailable}")
        lines.append(("# " if not j.available else "") + j.shell())
    return "\n".join(lines) + "\n"


def run_plan(planner: Planner, runner: Callable[[Job], int] | None = None, log: Callable[[str], None] = print) -> list[Job]:
    """Run the plan's runnable jobs in order; stops at the first failure with one PlmdError."""
    runner = runner or run_job
    done = []
    for j in planner.jobs:
        if not j.available:
            log(f"skipped (not runnable yet: {j.why_unavailable}): {j.shell()}")
            continue
        log(f"running: {j.shell()}")
        code = runner(j)
        if code != 0:
            raise PlmdError(f"`{j.shell()}` failed with exit code {code}; fix that and rerun the same plmd report --run "
                            "(finished episodes, pairs and training steps are kept).")
        done.append(j)
    return done


def run_job(job: Job) -> int:
    """One job as a child process of this Python (the same plmd); its stdout goes to our stderr,
    so that plmd report's own stdout holds only the report."""
    env = dict(os.environ)
    if job.argv[0] == "plmd":
        return subprocess.run([sys.executable, "-m", "plmd_cli", *job.argv[1:]], stdout=sys.stderr, env=env).returncode
    proc = subprocess.run([sys.executable, *job.argv[1:]], stdout=subprocess.PIPE, env=env)
    if proc.returncode == 0 and job.stdout:
        atomic_write_bytes(job.stdout, proc.stdout)  # a benchmark killed halfway leaves no half file
    return proc.returncode
