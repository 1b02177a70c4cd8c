#!/usr/bin/env python3
"""The paper's diffusion comparisons (Tables 2 and 3, and the fusion table) at one equal budget.

Every model row of `plmd report diffusion | ablations | network` needs a checkpoint of its own,
and ~90 minutes of training each on this project's 2-core CPU. This queue trains them one after
another (--workers at a time) on ONE reduced budget (BUDGET below, the only place it is written), together with a PLMD
reference trained on exactly that budget ("plmd-budget"), so that every row is compared like with
like; then it evaluates each checkpoint on the 12 held-out houses (all val pairs) and runs the
navigation cells its rows fill (the paper's plug-in, 50 episodes of the small episode set).

    .venv/bin/python scripts/variant_queue.py --list        # what is done, partial, to do (with commands)
    .venv/bin/python scripts/variant_queue.py --dry-run     # the commands a run would execute, in order
    nohup .venv/bin/python scripts/variant_queue.py > /dev/null 2>&1 &   # run it all; kill it any time
    .venv/bin/python scripts/variant_queue.py --only ir-sde --max-jobs 1 # one job of one variant
    nohup .venv/bin/python scripts/variant_queue.py --workers 2 > /dev/null 2>&1 &  # two jobs at once

Each time it runs it finishes first whatever a kill left half done (a checkpoint with its
train_state, an evaluation with pairs but no evaluation.json, a navigation run short of its
episodes), then takes the queue in order: every variant's training and evaluation (the map-quality
cells), then every navigation cell, each skipped when its record is complete. `plmd train`, `plmd evaluate` and
`plmd navigate` all resume in their --out folder, so a kill loses at most the steps since the last
snapshot (--ckpt-every) or the episode / pair in progress. Every child runs with one thread
(OMP_NUM_THREADS=1 unless --threads); stop the queue with `kill PID` (its child is stopped with
it, also when the queue is killed with -9); a second queue in the same folder is refused. Logs:
RUNS/budget/queue.log (what ran, when, exit codes) and RUNS/budget/logs/<job>.log (each child's
output). Run it from the repository root: the default data paths are relative to it.

Afterwards (or at any point):
    plmd report ablations --runs runs/budget --checkpoint runs/budget/ckpt/plmd-budget
    plmd report diffusion --runs runs/budget --checkpoint runs/budget/ckpt/plmd-budget
    plmd report network   --runs runs/budget --checkpoint runs/budget/ckpt/plmd-budget
(--checkpoint makes the budget's PLMD the tables' PLMD row; without it the rows would be compared
with the shipped model, trained ~9x longer, and the tables' training-budget note says so.)
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `python scripts/variant_queue.py` from a checkout without an install
    sys.path.insert(0, str(ROOT))

from plmd_cli.nav.plugin_options import PAPER_BELIEF, PAPER_GOAL  # noqa: E402  (imports nothing)
from plmd_cli.report.specs import BASE_STRATEGIES  # noqa: E402  (torch-free)

# ---- the budget (written down once) ---------------------------------------------------------------
#
# Data and recipe: the shipped checkpoint's (checkpoints/plmd-deep-h420/config.json `training`,
# scripts/train_default.sh): houses 0-179 (runs/data-h60 = houses 0-59, 48 train / 12 held-out val
# houses; runs/data-s120 = houses 60-179, all train; 6,384 training pairs), the `deep` net,
# categorical head, true layouts as supervision, batch 8, late t sampling, 25 default sampling
# steps, seed 0. fp32: the only precision this machine has (an AMD EPYC without bf16), pinned so
# that a GPU or an AMX CPU trains the same recipe. From scratch, so the rate is the default's
# from-scratch 5e-4, cosine-decayed to 0 over each stage, with the anneal's EMA 0.995 (an EMA of
# 0.999 over 1,800 steps would still hold 17 % of the random initial weights).
#
# Steps, from this machine's measured one-thread speeds (fp32, deep categorical, batch 8, 128 px,
# beside one other one-thread job, validation included; checkpoints/plmd-deep-h420/HISTORY.md):
#   obstacle network     1,653 s / 1,500 steps = 1.10 s per step (step 3b's anneal)
#   semantic network     2,044 s / 1,200 steps = 1.70 s per step (it also runs the obstacle chain;
#                        "a second anneal cycle")
#   one network alone    (ir-sde, no-obstacle: no guide) not measured; the semantic step less the
#                        obstacle chain's forward pass (~1/3 of an obstacle step) and SPADE: ~1.25 s
#                        (the one-shot baseline, one net without a chain: 1,486 s / 1,500 = 0.99 s)
#   (attention / cnn fusion and StrDiffusion's gray guide are not measured either: taken as PLMD's)
# (benchmarks/README.md's train_speed.py figure, 1.66 s per obstacle step on two threads, is a few
# synthetic steps with warm-up; the long runs above are what a stage costs.)
# Two networks, N steps each: N x (1.10 + 1.70) s <= 90 min = 5,400 s  ->  N <= 1,928; N = 1,800:
#   1,800 x 2.80 s = 5,040 s = 84 min (plmd-budget, strdiffusion, fusion-cnn, fusion-attention).
# One network: the two stages' steps together, 3,600 (plmd report's plan gives a one-network
# variant the default's two stages together, "the same number of updates"; the shipped one-shot
# baseline had that too): 3,600 x 1.25 s = 4,500 s = 75 min (ir-sde, no-obstacle).
# A faster machine (a GPU, an AMX CPU in bf16) runs the same steps sooner; the budget is the steps.
BUDGET: dict = {
    "data": "runs/data-h60,runs/data-s120",  # training data; evaluation: the first folder's val split
    "steps_per_network": 1800,
    "one_network_steps": 3600,  # = 2 x steps_per_network: equal updates
    "train": {  # `plmd train` options, the same for every row
        "arch": "deep", "head": "categorical", "precision": "fp32", "supervision": "truth", "batch-size": 8,
        "lr": 5e-4, "lr-decay": "cosine", "ema-decay": 0.995, "t-sampling": "late", "default-steps": 25,
        "seed": 0, "ckpt-every": 200, "val-every": 600,
    },
    "eval_limit": None,  # all 456 val pairs of the 12 held-out houses
    "episodes": 50,  # the small episode set's first 50 per task (houses 5000-5019; scripts/nav_table.sh)
    "nav_seed": 1,  # scripts/nav_table.sh's: the same episodes as results/nav
}
# How the default data is made when it is missing (scripts/train_default.sh step 1; one worker).
COLLECT = {
    "runs/data-h60": ["--scenes", "60", "--seed", "0", "--augment", "2"],
    "runs/data-s120": ["--scenes", "120", "--seed", "60", "--augment", "2", "--val-fraction", "0"],
}
PLUGIN = ["--plmd-goal", PAPER_GOAL, "--plmd-belief", PAPER_BELIEF]  # the paper's plug-in (the tables')

# The queue: (name, what it is, `plmd train` flags or None for no training of its own, navigation
# cells as (task, extra navigate flags, folder suffix)). Tasks use the report's base strategies.
ALL_TASKS = ("on", "iin", "mron")
ITEMS: tuple = (
    ("plmd-budget", "PLMD on the budget: every table's PLMD row", [], [(t, [], "") for t in ALL_TASKS]),
    ("ir-sde", "IR-SDE (Table 2) = (Diffusion) w/o G_phi (Table 3): one network on the combined map",
     ["--variant", "ir-sde"], [(t, [], "") for t in ALL_TASKS]),
    ("strdiffusion", "StrDiffusion (Table 2): a gray-structure guide", ["--variant", "strdiffusion"], [("mron", [], "")]),
    ("no-obstacle", "w/o Obstacle Map (Table 3): the semantic network without a guide", ["--variant", "no-obstacle"],
     [(t, [], "") for t in ALL_TASKS]),
    ("fusion-cnn", "CNN Fusion (network table)", ["--fusion", "cnn"], [("iin", [], "")]),
    ("fusion-attention", "Attention Fusion (network table)", ["--fusion", "attention"], [("iin", [], "")]),
    ("plmd-budget-plugin", "Table 3's plug-in ablations (w/o Clustering, Image Replacement) on plmd-budget", None,
     [(t, ["--no-clustering"], "-nocluster") for t in ALL_TASKS]
     + [(t, ["--image-replacement"], "-imgrep") for t in ("on", "mron")]),  # the paper ran none on IIN
)
# Minutes per job, for --list (one thread on this machine): training from the step times above;
# evaluate ~15 min (HISTORY.md, "evaluate 15 min"); navigation, 50 episodes with the paper's plug-in,
# as this queue ran them on 2026-12-25 (--workers 2, AMD EPYC Zen 5, queue.log): ON prior 3.6-4.6 min,
# IIN 6.5-7.6, MRON 10.6-12.2; collect 6 / 12 min on two workers, x1.4 on one (benchmarks: 96 vs 132 pairs/min).
SECONDS_PER_STEP = {"guide": 1.10, "main_with_guide": 1.70, "one_network": 1.25}
MINUTES = {"evaluate": 15, "episodes": 1, "on": 5, "iin": 8, "mron": 12, "runs/data-h60": 9, "runs/data-s120": 17}

DONE, PARTIAL, TODO, BLOCKED = "done", "partial", "to do", "blocked"
POLL_SECONDS = 2.0  # how often a run with children looks for one that finished
NAV_KINDS = ("episodes", "navigate")


# ---- jobs -----------------------------------------------------------------------------------------


@dataclass(eq=False)  # a job is itself: compared by identity
class Job:
    item: str
    kind: str  # collect | episodes | train | evaluate | navigate
    out: Path  # the folder the job writes (its record)
    argv: list[str]  # `plmd ...`
    minutes: float
    state: str = TODO
    detail: str = ""
    needs: list["Job"] = field(default_factory=list)
    data: list[str] = field(default_factory=list)  # dataset folders it reads that no job of the queue makes

    @property
    def name(self) -> str:
        if self.kind in ("train", "evaluate"):
            return f"{self.item}-{self.kind}"
        return f"{self.kind}-{self.out.name}"  # collect-data-h60, episodes-on, navigate-on-prior-ir-sde

    def shell(self) -> str:
        return shlex.join(self.argv)


def _read_json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _ids(path: Path) -> set[str]:
    """Episode ids of a .jsonl record file (a torn last line is ignored, as plmd reads it)."""
    try:
        lines = path.read_text().split("\n")[:-1]
    except OSError:
        return set()
    ids = set()
    for line in lines:
        try:
            ids.add(str(json.loads(line)["episode_id"]))
        except (ValueError, KeyError, TypeError):
            pass
    return ids


def train_state(out: Path, variant: str, fusion: str, stages: dict[str, int]) -> tuple[str, str]:
    """(state, detail) of a checkpoint folder that should hold `stages` ({stage: steps})."""
    cfg = _read_json(out / "config.json")
    if cfg is None:
        # (a kill before the first snapshot's config.json: nothing to resume, it starts over)
        return TODO, ""
    model = cfg.get("model") or {}
    want = {"variant": variant, **({"fusion": fusion} if variant in ("plmd", "strdiffusion") else {})}
    other = {k: model.get(k) for k in want if model.get(k) != want[k]}
    if other:
        return BLOCKED, f"{out} holds another model ({other}); move it away"
    recorded = (cfg.get("training") or {}).get("stages") or {}
    parts, done = [], True
    for stage, steps in stages.items():
        info = recorded.get(stage) or {}
        k = int(info.get("steps_done", 0))
        done = done and bool(info.get("done")) and k >= steps
        parts.append(f"{stage} {k:,}/{steps:,}")
    return (DONE if done else PARTIAL), ", ".join(parts)


def job_state(job: Job) -> tuple[str, str]:
    out = job.out
    if job.kind == "collect":
        if (out / "dataset.json").is_file():
            return DONE, ""
        return (PARTIAL, "resumes") if out.exists() else (TODO, "")
    if job.kind == "episodes":
        return (DONE, "") if (out / "episodes.json.gz").is_file() else (TODO, "")
    if job.kind == "train":
        return train_state(out, *job.train_key)  # type: ignore[attr-defined]
    if job.kind == "evaluate":
        if (out / "evaluation.json").is_file():
            return DONE, ""
        return (PARTIAL, f"{len(_ids_pairs(out))} pairs scored; resumes") if (out / "pairs.jsonl").exists() else (TODO, "")
    if job.kind == "navigate":
        run = _read_json(out / "run.json")
        if run is None:
            return TODO, ""
        n = int(run.get("num_episodes") or 0)
        k = len(_ids(out / "episodes.jsonl") | _ids(out / "skipped.jsonl"))
        if n and k >= n:
            return DONE, f"{k}/{n} episodes"
        return PARTIAL, f"{k}/{n or '?'} episodes; resumes"
    raise ValueError(job.kind)


def _ids_pairs(out: Path) -> list[str]:
    try:
        return [x for x in (out / "pairs.jsonl").read_text().split("\n")[:-1] if x.strip()]
    except OSError:
        return []


def parse_override(text: str, budget: dict) -> None:
    """KEY=VALUE into `budget`: a top-level key (steps_per_network, one_network_steps, eval_limit,
    episodes, nav_seed) or a `plmd train` option (arch, lr, ...); VALUE as JSON where it parses."""
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise SystemExit(f"--budget-override wants KEY=VALUE, got {text!r}")
    try:
        value = json.loads(raw)
    except ValueError:
        value = raw
    if key in budget and key not in ("train", "data"):
        budget[key] = value
    else:
        budget["train"][key.replace("_", "-")] = value


def build_queue(budget: dict, runs: Path, data: str, default_data: bool) -> list[Job]:
    base = runs / "budget"
    folders = [d for d in data.split(",") if d]
    prep: list[Job] = []
    missing = [d for d in folders if not (Path(d) / "dataset.json").is_file()]
    if default_data:
        for d in folders:
            if d in COLLECT:
                prep.append(Job("data", "collect", Path(d), ["plmd", "collect", *COLLECT[d], "--out", d, "--workers", "1"],
                                MINUTES.get(d, 10)))
        missing = [d for d in missing if d not in COLLECT]
    episodes = {}
    for t in ALL_TASKS:  # one episode file per task, written once; every row of a task runs it
        ep = base / "episodes" / t
        episodes[t] = Job("episodes", "episodes", ep, ["plmd", "navigate", "--task", t, "--num-episodes",
                                                       str(budget["episodes"]), "--seed", str(budget["nav_seed"]),
                                                       "--episodes-only", "--out", str(ep)], MINUTES["episodes"])
    recipe = []
    for k, v in budget["train"].items():
        recipe += [f"--{k}", str(v)]
    # An episode file is made just before the first navigation of its task (so training starts first).
    jobs: list[Job] = list(prep)
    trains: dict[str, Job] = {}
    for name, _what, flags, cells in ITEMS:
        if flags is None:  # no checkpoint of its own: plmd-budget's
            ckpt, train = base / "ckpt" / "plmd-budget", trains["plmd-budget"]
        else:
            ckpt = base / "ckpt" / name
            variant = flags[flags.index("--variant") + 1] if "--variant" in flags else "plmd"
            fusion = flags[flags.index("--fusion") + 1] if "--fusion" in flags else "spade"
            two = variant in ("plmd", "strdiffusion")
            n = int(budget["steps_per_network"]) if two else int(budget["one_network_steps"])
            stages = {"obstacle": n, "semantic": n} if two else {"semantic": n}
            seconds = n * (SECONDS_PER_STEP["guide"] + SECONDS_PER_STEP["main_with_guide"]) if two \
                else n * SECONDS_PER_STEP["one_network"]
            argv = ["plmd", "train", "--data", data, "--out", str(ckpt), *flags, "--stage", "all", "--steps", str(n), *recipe]
            train = Job(name, "train", ckpt, argv, seconds / 60, needs=list(prep), data=missing)
            train.train_key = (variant, fusion, stages)  # type: ignore[attr-defined]
            trains[name] = train
            jobs.append(train)
            ev = ["plmd", "evaluate", "--data", folders[0], "--checkpoint", str(ckpt), "--split", "val",
                  "--out", str(base / f"eval-{name}")]
            if budget.get("eval_limit"):
                ev += ["--limit", str(budget["eval_limit"])]
            jobs.append(Job(name, "evaluate", base / f"eval-{name}", ev, MINUTES["evaluate"], needs=[train],
                            data=[d for d in missing if d == folders[0]]))
        for task, extra, suffix in cells:
            strategy = BASE_STRATEGIES[task]
            out = base / "nav" / f"{task}-{strategy}-{name.removesuffix('-plugin')}{suffix}"
            ep = episodes[task]
            if ep not in jobs:
                jobs.append(ep)
            argv = ["plmd", "navigate", "--task", task, "--episodes", str(ep.out / "episodes.json.gz"),
                    "--num-episodes", str(budget["episodes"]), "--seed", str(budget["nav_seed"]), "--strategy", strategy,
                    "--plmd", str(ckpt), *PLUGIN, *extra, "--out", str(out)]
            jobs.append(Job(name, "navigate", out, argv, MINUTES[task] * budget["episodes"] / 50, needs=[train, ep]))
    # Map quality first: every training and evaluation before any navigation, so the paper's
    # map-quality claims (Table 2's PSNR, Table 3's model rows) are settled first; a navigation
    # job still comes after what it needs (its checkpoint, its episode file).
    jobs = [j for j in jobs if j.kind not in NAV_KINDS] + [j for j in jobs if j.kind in NAV_KINDS]
    for job in jobs:  # in order: what a job needs comes before it
        job.state, job.detail = job_state(job)
        if job.state == DONE:
            continue
        stuck = [n for n in job.needs if n.state == BLOCKED]
        if job.data:
            job.state, job.detail = BLOCKED, f"no dataset at {', '.join(job.data)} (plmd collect; see COLLECT)"
        elif stuck:
            job.state, job.detail = BLOCKED, f"needs {stuck[0].name}, which is blocked"
    return jobs


def with_resume(job: Job) -> list[str]:
    """The command as it runs now: a training whose folder holds a checkpoint continues it."""
    if job.kind == "train" and (job.out / "config.json").is_file():
        return job.argv + ["--resume"]
    return job.argv


def select(jobs: list[Job], only: list[str]) -> list[Job]:
    """The jobs of --only's items and what they need (the data, the episode files, a checkpoint)."""
    if not only:
        return jobs
    keep: list[Job] = []

    def add(j: Job) -> None:
        for n in j.needs:
            add(n)
        if j not in keep:
            keep.append(j)

    for j in jobs:
        if j.item in only:
            add(j)
    order = {id(j): i for i, j in enumerate(jobs)}
    return sorted(keep, key=lambda j: order[id(j)])


def pending(jobs: list[Job]) -> list[Job]:
    """What a run does, in order: what a kill left half done first (after anything it still
    needs), then the rest in the queue's order."""
    out: list[Job] = []

    def add(j: Job) -> None:
        if j.state in (PARTIAL, TODO) and j not in out:
            for n in j.needs:
                add(n)
            out.append(j)

    for j in [j for j in jobs if j.state == PARTIAL] + jobs:
        add(j)
    return out


# ---- output ---------------------------------------------------------------------------------------


def env_prefix(threads: int) -> str:
    return f"OMP_NUM_THREADS={threads} "


def budget_line(budget: dict, data: str) -> str:
    t = budget["train"]
    pairs = f"the first {budget['eval_limit']} val pairs" if budget.get("eval_limit") else "all val pairs"
    return (f"budget: {t.get('arch')} {t.get('head')} nets, {t.get('precision')}, {budget['steps_per_network']:,} steps per "
            f"network (one-network variants {budget['one_network_steps']:,}), batch {t.get('batch-size')}, lr {t.get('lr')} "
            f"{t.get('lr-decay')}, data {data}; evaluation on {pairs}; {budget['episodes']} episodes per navigation cell")


def _job_lines(j: Job, threads: int) -> list[str]:
    detail = f"  ({j.detail})" if j.detail else ""
    lines = [f"  {j.state:8s} {j.kind:9s} {j.out}{detail}  ~{j.minutes:.0f} min"]
    if j.state != DONE:
        lines.append(f"           {env_prefix(threads)}{shlex.join(with_resume(j))}")
    return lines


def list_queue(jobs: list[Job], budget: dict, runs: Path, data: str, threads: int) -> str:
    counts = {s: sum(j.state == s for j in jobs) for s in (DONE, PARTIAL, TODO, BLOCKED)}
    left = sum(j.minutes for j in jobs if j.state != DONE)
    lines = [f"# variant queue in {runs / 'budget'}; {budget_line(budget, data)}",
             f"# {counts[DONE]} done, {counts[PARTIAL]} partial, {counts[TODO]} to do"
             + (f", {counts[BLOCKED]} blocked" if counts[BLOCKED] else "")
             + f"; about {left / 60:.1f} h of work left at one thread on this machine's measured speeds"]
    what = {name: text for name, text, _, _ in ITEMS}
    what |= {"data": "the training data (scripts/train_default.sh step 1)", "episodes": "the episode files (seed "
             f"{budget['nav_seed']}, as scripts/nav_table.sh)"}
    groups: dict[str, list[Job]] = {}
    for j in jobs:  # shown by item, in the queue's order
        groups.setdefault(j.item, []).append(j)
    for item in sorted(groups, key=lambda g: (g not in ("data", "episodes"), g != "data")):
        lines += ["", f"{item}: {what.get(item, '')}"]
        for j in groups[item]:
            lines += _job_lines(j, threads)
    nxt = pending(jobs)
    lines += ["", f"# next: {nxt[0].name}" if nxt else "# nothing left to run"]
    ck = runs / "budget" / "ckpt" / "plmd-budget"
    lines += [f"# tables: plmd report {t} --runs {runs / 'budget'} --checkpoint {ck}" for t in ("diffusion", "ablations", "network")]
    return "\n".join(lines) + "\n"


# ---- running --------------------------------------------------------------------------------------


class Stop(Exception):
    pass


@dataclass
class Running:
    job: Job
    child: subprocess.Popen
    t0: float  # time.time() at its start


_running: dict[str, Running] = {}  # job name -> the job in progress (the signal handler stops them)


def _on_signal(signum, _frame):
    # Only signal here: an interrupted wait holds Popen's lock, so the waiting happens in stop_all.
    for r in _running.values():
        if r.child.poll() is None:
            r.child.terminate()
    raise Stop(signal.Signals(signum).name)


def _die_with_parent() -> None:
    """In the child: receive SIGTERM when the queue dies, even by kill -9 (Linux)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def log_line(path: Path, text: str) -> None:
    line = f"{time.strftime('%Y-%m-%d %H:%M:%S')} {text}"
    print(line, flush=True)
    with path.open("a") as f:
        f.write(line + "\n")


def start_job(job: Job, threads: int, logs: Path) -> None:
    argv = with_resume(job)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads))
    logs.mkdir(parents=True, exist_ok=True)
    with (logs / f"{job.name}.log").open("a") as out:  # the child keeps its own copy of the descriptor
        out.write(f"\n==== {time.strftime('%Y-%m-%d %H:%M:%S')} {env_prefix(threads)}{shlex.join(argv)}\n")
        out.flush()
        child = subprocess.Popen([sys.executable, "-m", "plmd_cli", *argv[1:]], stdout=out, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, env=env, preexec_fn=_die_with_parent)
    _running[job.name] = Running(job, child, time.time())


def stop_all() -> None:
    """Stopped by a signal: give every child its time to exit (a training writes its snapshot)."""
    for r in _running.values():
        if r.child.poll() is None:
            r.child.terminate()
    for r in _running.values():
        try:
            r.child.wait(timeout=60)
        except subprocess.TimeoutExpired:
            r.child.kill()
            r.child.wait()
    _running.clear()


def startable(todo: list[Job], running: set[str]) -> Job | None:
    """The first pending job that is not running and whose needs are all done and exited (a
    training's record reads done a moment before its process has written its last file)."""
    for job in todo:
        if job.name not in running and all(n.state == DONE and n.name not in running for n in job.needs):
            return job
    return None


def check_budget(path: Path, budget: dict, data: str, log: Path) -> None:
    """The budget is recorded once per runs folder; a run with another budget is refused."""
    mine = {k: v for k, v in budget.items() if k != "data"}
    old = _read_json(path)
    if old is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({**mine, "data": data}, indent=1, sort_keys=True) + "\n")
        return
    if {k: v for k, v in old.items() if k != "data"} != json.loads(json.dumps(mine)):
        raise SystemExit(f"{path} records another budget than this run's; every row of a table needs the same one. "
                         "Use another --runs, or delete the folder to start over.")
    if old.get("data") != data:
        log_line(log, f"note: this runs folder was started on data {old.get('data')}, now {data} (same houses, "
                 "other paths, is fine; other houses are not)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", action="store_true", help="what is done, partial and to do, with the commands")
    ap.add_argument("--dry-run", action="store_true", help="print the commands a run would execute, without running them")
    ap.add_argument("--only", default="", help="comma list of queue items (and what they need): " + ", ".join(i[0] for i in ITEMS))
    ap.add_argument("--runs", default="runs", help="runs folder; the queue writes RUNS/budget/ (default runs)")
    ap.add_argument("--data", default=None, help=f"training data (default {BUDGET['data']}, collected when missing)")
    ap.add_argument("--threads", type=int, default=1, help="OMP_NUM_THREADS of every child (default 1)")
    ap.add_argument("--max-jobs", type=int, default=0, help="stop after this many jobs (default: all)")
    ap.add_argument("--workers", type=int, default=1,
                    help="jobs at once (default 1); 2 on a 2-core machine: two one-thread jobs share it well, a third slows all")
    ap.add_argument("--budget-override", action="append", default=[], metavar="KEY=VALUE",
                    help="tests and trials only: change the budget (e.g. steps_per_network=2 arch=tiny); recorded in RUNS/budget/budget.json")
    args = ap.parse_args(argv)
    if args.workers < 1:
        raise SystemExit("--workers must be 1 or more.")

    budget = json.loads(json.dumps(BUDGET))
    for text in args.budget_override:
        parse_override(text, budget)
    data = args.data or budget["data"]
    runs = Path(args.runs)
    only = [x for x in args.only.split(",") if x]
    unknown = set(only) - {i[0] for i in ITEMS}
    if unknown:
        raise SystemExit(f"--only: unknown item(s) {', '.join(sorted(unknown))}; the queue: {', '.join(i[0] for i in ITEMS)}")
    jobs = select(build_queue(budget, runs, data, args.data is None), only)
    if args.list:
        sys.stdout.write(list_queue(jobs, budget, runs, data, args.threads))
        return 0
    nxt = pending(jobs)
    if args.max_jobs:
        nxt = nxt[: args.max_jobs]
    if args.dry_run:
        for i, j in enumerate(nxt):
            note = f" ({j.state}: {j.detail})" if j.state == PARTIAL else ""
            print(f"# {'next' if i == 0 else 'then'}: {j.name}{note}")
            print(env_prefix(args.threads) + shlex.join(with_resume(j)))
        if not nxt:
            print("# nothing left to run")
        blocked = [j for j in jobs if j.state == BLOCKED]
        for j in blocked:
            print(f"# blocked: {j.name}: {j.detail}")
        return 0

    base = runs / "budget"
    base.mkdir(parents=True, exist_ok=True)
    log = base / "queue.log"
    lock = (base / "queue.lock").open("a+")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise SystemExit(f"another variant queue is running in {base} (its lock: {base / 'queue.lock'}).") from None
    check_budget(base / "budget.json", budget, data, log)
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    log_line(log, f"start (pid {os.getpid()}): {shlex.join(sys.argv)}; {budget_line(budget, data)}")
    ran, failed = 0, 0
    try:
        while True:
            for name, r in list(_running.items()):  # collect the finished children
                code = r.child.poll()
                if code is None:
                    continue
                del _running[name]
                job, minutes = r.job, (time.time() - r.t0) / 60
                state, detail = job_state(job)
                if code != 0:
                    log_line(log, f"failed {job.name}: exit code {code} after {minutes:.1f} min; see {base / 'logs' / (job.name + '.log')}")
                    failed = failed or code
                elif state != DONE:
                    log_line(log, f"stop: {job.name} exited 0 after {minutes:.1f} min but its record is {state} ({detail})")
                    failed = failed or 1
                else:
                    log_line(log, f"done {job.name} in {minutes:.1f} min{' (' + detail + ')' if detail else ''}")
                    ran += 1
            jobs = select(build_queue(budget, runs, data, args.data is None), only)
            todo = [j for j in pending(jobs) if j.name not in _running]
            room = args.workers - len(_running)
            if args.max_jobs:
                room = min(room, args.max_jobs - ran - len(_running))
            # After a failure or at --max-jobs nothing new starts; the running ones finish.
            job = startable(todo, set(_running)) if room > 0 and not failed else None
            if job is not None:
                log_line(log, f"run {job.name} ({job.state}{': ' + job.detail if job.detail else ''}): "
                         f"{env_prefix(args.threads)}{shlex.join(with_resume(job))}")
                start_job(job, args.threads, base / "logs")
                continue
            if _running:  # wait for a child (a job that needs a running one waits for it here)
                time.sleep(POLL_SECONDS)
                continue
            if failed:
                return failed
            if args.max_jobs and ran >= args.max_jobs:
                log_line(log, f"stop: --max-jobs {args.max_jobs} ran; {len(todo)} job(s) left")
                return 0
            if not todo:
                blocked = [j for j in jobs if j.state == BLOCKED]
                for j in blocked:
                    log_line(log, f"blocked: {j.name}: {j.detail}")
                log_line(log, "queue finished" if not blocked else "nothing runnable is left")
                return 1 if blocked else 0
            waiting = [n for n in todo[0].needs if n.state != DONE]
            log_line(log, f"stop: {todo[0].name} needs {', '.join(n.name for n in waiting)} ({waiting[0].state}: {waiting[0].detail})")
            return 1
    except Stop as e:
        stop_all()
        log_line(log, f"stopped by {e}; rerun to resume")
        return 143

if __name__ == "__main__":
    sys.exit(main())
