"""scripts/variant_queue.py: the queue that trains, evaluates and navigates every model row of
Tables 2 and 3 (and the fusion table) on one budget.

Fake checkpoint and record folders check what it skips, resumes and refuses; one real toy run
(a tiny net, 2 steps per network, via --budget-override) checks that it resumes a real checkpoint;
and records written where the queue writes them, with the settings its commands give, must leave
`plmd report ablations | diffusion | network --plan` with nothing to run.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from plmd_cli.report.build import ReportConfig, build_report
from plmd_cli.report.plan import make_plan
from tests.report.fixture_runs import TRAINING, _agg, write_checkpoint, write_nav

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "variant_queue.py"


@pytest.fixture(scope="module")
def q():
    spec = importlib.util.spec_from_file_location("variant_queue", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["variant_queue"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    del sys.modules["variant_queue"]


def fake_data(root: Path) -> str:
    """Two dataset folders as the queue sees them (dataset.json present), comma-joined."""
    folders = [root / "data-h60", root / "data-s120"]
    for f in folders:
        f.mkdir(parents=True)
        (f / "dataset.json").write_text("{}")
    return ",".join(map(str, folders))


def stages(**steps) -> dict:
    return {"dataset": "data-h60,data-s120",
            "stages": {s: {"done": True, "steps_done": n, "seconds": 1.0} for s, n in steps.items()},
            # as plmd train records it: the model's settings nested under "model"
            "train_config": {"batch_size": 8, "lr": 0.0005, "lr_decay": "cosine", "ema_decay": 0.995,
                             "supervision": "truth", "t_sampling": "late", "precision": "fp32", "seed": 0,
                             "model": {"arch": "deep", "head": "categorical", "default_steps": 25, "variant": "plmd"}}}


def dry_run(q, capsys, *args) -> tuple[list[str], list[str]]:
    assert q.main([*args, "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    return [x for x in lines if x.startswith("#")], [x for x in lines if not x.startswith("#")]


def test_the_queue_skips_finished_records_and_resumes_what_a_kill_left_first(q, tmp_path, capsys):
    runs, data = tmp_path / "runs", fake_data(tmp_path)
    base = runs / "budget"
    n = q.BUDGET["steps_per_network"]
    write_checkpoint(base / "ckpt/plmd-budget", sha="1" * 64, training=stages(obstacle=n, semantic=n))
    (base / "eval-plmd-budget").mkdir(parents=True)
    (base / "eval-plmd-budget/evaluation.json").write_text("{}")
    for t in ("on", "iin"):
        (base / "episodes" / t).mkdir(parents=True)
        (base / "episodes" / t / "episodes.json.gz").write_bytes(b"")
    write_nav(base, "nav/on-prior-plmd-budget", "on", "prior", n=50, plmd={})  # finished
    # ir-sde killed 400 steps into its one network: a snapshot and its train_state.
    write_checkpoint(base / "ckpt/ir-sde", variant="ir-sde", sha="2" * 64,
                     training={"stages": {"semantic": {"done": False, "steps_done": 400}}})
    (base / "ckpt/ir-sde/train_state.pt").write_bytes(b"state")

    heads, cmds = dry_run(q, capsys, "--runs", str(runs), "--data", data)
    assert heads[0] == f"# next: ir-sde-train (partial: semantic 400/{2 * n:,})"
    assert cmds[0] == (f"OMP_NUM_THREADS=1 plmd train --data {data} --out {base}/ckpt/ir-sde --variant ir-sde --stage all "
                       f"--steps {2 * n} --arch deep --head categorical --precision fp32 --supervision truth --batch-size 8 "
                       "--lr 0.0005 --lr-decay cosine --ema-decay 0.995 --t-sampling late --default-steps 25 --seed 0 "
                       "--ckpt-every 200 --val-every 600 --resume")
    # Then the queue's order: every training and evaluation before any navigation; plmd-budget's
    # finished training, evaluation and ON run are not redone.
    assert heads[1:5] == ["# then: ir-sde-evaluate", "# then: strdiffusion-train", "# then: strdiffusion-evaluate",
                          "# then: no-obstacle-train"]
    first_nav = next(i for i, h in enumerate(heads) if "navigate" in h or "episodes" in h)
    assert all("train" in h or "evaluate" in h for h in heads[1:first_nav])
    assert heads[first_nav] == "# then: navigate-iin-iin-plmd-budget"
    assert cmds[first_nav] == (f"OMP_NUM_THREADS=1 plmd navigate --task iin --episodes {base}/episodes/iin/episodes.json.gz "
                               f"--num-episodes 50 --seed 1 --strategy iin --plmd {base}/ckpt/plmd-budget --plmd-goal candidate "
                               f"--plmd-belief chain --out {base}/nav/iin-iin-plmd-budget")
    assert not any(f"--out {base}/ckpt/plmd-budget" in c or "eval-plmd-budget" in c or "on-prior-plmd-budget " in c + " "
                   for c in cmds)
    fresh = [c for c in cmds if "plmd train" in c and "--out " + str(base / "ckpt/strdiffusion") in c]
    assert fresh and not fresh[0].endswith("--resume")  # nothing to resume there: a fresh start

    assert q.main(["--runs", str(runs), "--data", data, "--list"]) == 0
    listing = capsys.readouterr().out
    assert f"  done     train     {base}/ckpt/plmd-budget  (obstacle {n:,}/{n:,}, semantic {n:,}/{n:,})" in listing
    assert f"  partial  train     {base}/ckpt/ir-sde  (semantic 400/{2 * n:,})" in listing
    assert cmds[0] in listing  # the resume command, under its line
    assert f"  done     evaluate  {base}/eval-plmd-budget" in listing
    assert "# 5 done, 1 partial, 26 to do;" in listing
    assert "# next: ir-sde-train" in listing
    assert f"plmd report ablations --runs {base} --checkpoint {base}/ckpt/plmd-budget" in listing

    # Later ir-sde finished training and was killed 10 episodes into its ON run: that run goes first.
    write_checkpoint(base / "ckpt/ir-sde", variant="ir-sde", sha="2" * 64, training=stages(semantic=2 * n))
    write_nav(base, "nav/on-prior-ir-sde", "on", "prior", n=10, num=50, plmd={})
    heads, cmds = dry_run(q, capsys, "--runs", str(runs), "--data", data, "--max-jobs", "2")
    assert heads == ["# next: navigate-on-prior-ir-sde (partial: 10/50 episodes; resumes)",
                     "# then: ir-sde-evaluate"]
    assert cmds[0].endswith(f"--out {base}/nav/on-prior-ir-sde")


def test_only_one_item_with_what_it_needs_and_a_foreign_folder_is_blocked_not_overwritten(q, tmp_path, capsys):
    runs, data = tmp_path / "runs", fake_data(tmp_path)
    base = runs / "budget"
    _, cmds = dry_run(q, capsys, "--runs", str(runs), "--data", data, "--only", "plmd-budget-plugin", "--max-jobs", "2")
    # The plug-in ablations run on plmd-budget's checkpoint: it is trained first.
    assert len(cmds) == 2 and f"plmd train --data {data} --out {base}/ckpt/plmd-budget --stage all" in cmds[0]
    assert "--episodes-only --out " + str(base / "episodes/on") in cmds[1]
    write_checkpoint(base / "ckpt/strdiffusion", variant="plmd", sha="3" * 64, training=stages(obstacle=5, semantic=5))
    heads, cmds = dry_run(q, capsys, "--runs", str(runs), "--data", data)
    assert not any("ckpt/strdiffusion" in c for c in cmds)
    blocked = [h for h in heads if h.startswith("# blocked")]
    assert blocked[0].startswith("# blocked: strdiffusion-train:") and "holds another model" in blocked[0]
    assert len(blocked) == 3  # its training, evaluation and MRON run
    assert any("--out " + str(base / "ckpt/no-obstacle") in c for c in cmds)  # the rest of the queue goes on
    # A dataset named by --data that is not there blocks every training, and says so.
    heads, cmds = dry_run(q, capsys, "--runs", str(runs), "--data", str(tmp_path / "nowhere"))
    assert all("--episodes-only" in c for c in cmds) and any("no dataset at" in h for h in heads)
    # The default data is collected when missing, as scripts/train_default.sh does.
    jobs = q.build_queue(q.BUDGET, runs, "runs/data-h60,runs/data-s120", default_data=True)
    assert [j.shell() for j in jobs[:2]] == [
        "plmd collect --scenes 60 --seed 0 --augment 2 --out runs/data-h60 --workers 1",
        "plmd collect --scenes 120 --seed 60 --augment 2 --val-fraction 0 --out runs/data-s120 --workers 1"]


def test_the_budget_is_written_once_per_runs_folder(q, tmp_path):
    path, log = tmp_path / "budget" / "budget.json", tmp_path / "queue.log"
    budget = json.loads(json.dumps(q.BUDGET))
    q.check_budget(path, budget, "a,b", log)
    assert json.loads(path.read_text())["steps_per_network"] == q.BUDGET["steps_per_network"]
    q.check_budget(path, budget, "/elsewhere/a,/elsewhere/b", log)  # the same data under other paths: noted
    assert "started on data a,b" in log.read_text()
    q.parse_override("steps_per_network=900", budget)
    q.parse_override("arch=small", budget)
    assert budget["steps_per_network"] == 900 and budget["train"]["arch"] == "small"
    with pytest.raises(SystemExit, match="another budget"):
        q.check_budget(path, budget, "a,b", log)


def test_a_real_toy_checkpoint_is_resumed_to_the_budget_and_then_skipped(q, tmp_path):
    from tests.report.toydata import write_toy_dataset

    data = str(write_toy_dataset(tmp_path / "data"))
    runs = tmp_path / "runs"
    overrides = ["steps_per_network=2", "one_network_steps=4", "arch=tiny", "eval_limit=1", "val-every=100"]
    budget = json.loads(json.dumps(q.BUDGET))
    for o in overrides:
        q.parse_override(o, budget)
    train = next(j for j in q.build_queue(budget, runs, data, False) if j.kind == "train")
    # A run stopped after one obstacle step (the queue's own command, cut short).
    argv = [a for a in train.argv[1:]]
    argv[argv.index("--stage") + 1], argv[argv.index("--steps") + 1] = "obstacle", "1"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "plmd_cli", *argv], check=True, capture_output=True, env=env, timeout=300)
    assert train.out.joinpath("config.json").is_file()

    queue = [sys.executable, str(SCRIPT), "--runs", str(runs), "--data", data, "--only", "plmd-budget",
             *[x for o in overrides for x in ("--budget-override", o)]]
    done = subprocess.run([*queue, "--max-jobs", "1"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    cfg = json.loads(train.out.joinpath("config.json").read_text())
    assert {s: (i["done"], i["steps_done"]) for s, i in cfg["training"]["stages"].items()} == {
        "obstacle": (True, 2), "semantic": (True, 2)}
    log = (runs / "budget/queue.log").read_text()
    assert "run plmd-budget-train (partial: obstacle 1/2, semantic 0/2)" in log and "--resume" in log
    assert "done plmd-budget-train" in log and "stop: --max-jobs 1 ran" in log
    assert "checkpoint written" in (runs / "budget/logs/plmd-budget-train.log").read_text()
    assert json.loads((runs / "budget/budget.json").read_text())["train"]["arch"] == "tiny"
    listing = subprocess.run([*queue, "--list"], capture_output=True, text=True, env=env, timeout=120).stdout
    assert f"  done     train     {train.out}  (obstacle 2/2, semantic 2/2)" in listing
    assert "# next: plmd-budget-evaluate" in listing


def test_two_workers_run_two_independent_jobs_at_once_and_hold_back_what_needs_a_running_one(q, tmp_path):
    from tests.report.toydata import write_toy_dataset

    data = str(write_toy_dataset(tmp_path / "data"))
    runs = tmp_path / "runs"
    overrides = ["one_network_steps=2", "arch=tiny", "eval_limit=1", "val-every=100"]
    queue = [sys.executable, str(SCRIPT), "--runs", str(runs), "--data", data, "--only", "ir-sde,no-obstacle",
             *[x for o in overrides for x in ("--budget-override", o)], "--workers", "2", "--max-jobs", "2"]
    done = subprocess.run(queue, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    events = [line.split(" ", 2)[2].split(" (")[0].split(" in ")[0]
              for line in (runs / "budget/queue.log").read_text().splitlines() if " run " in line or " done " in line]
    # ir-sde's evaluation needs its running training, so the second worker takes no-obstacle's.
    assert events[:2] == ["run ir-sde-train", "run no-obstacle-train"]
    assert sorted(events[2:]) == ["done ir-sde-train", "done no-obstacle-train"]


def test_a_job_waits_until_what_it_needs_has_exited_even_when_its_record_reads_done(q):
    train = q.Job("x", "train", Path("ckpt/x"), ["plmd", "train"], 1, state=q.DONE)
    evaluate = q.Job("x", "evaluate", Path("eval-x"), ["plmd", "evaluate"], 1, needs=[train])
    assert q.startable([evaluate], running={train.name}) is None  # its process still writes files
    assert q.startable([evaluate], running=set()) is evaluate


# ---- the report: every cell the queue fills, and nothing else to plan ---------------------------------


def write_queue_records(q, base: Path, shas: dict) -> None:
    """A checkpoint, evaluation and navigation record for each job of the queue, where it writes
    them and with what its commands would record."""
    n, one = q.BUDGET["steps_per_network"], q.BUDGET["one_network_steps"]
    for job in q.build_queue(q.BUDGET, base.parent, "data-h60,data-s120", False):
        if job.kind == "train":
            variant, fusion, st = job.train_key
            write_checkpoint(job.out, variant, fusion, sha=shas[job.item], default_steps=25,
                             training=stages(**({"obstacle": n, "semantic": n} if len(st) == 2 else {"semantic": one})))
        elif job.kind == "evaluate":
            ckpt = job.argv[job.argv.index("--checkpoint") + 1]
            model = json.loads((Path(ckpt) / "config.json").read_text())["model"]
            agg = {"plmd": _agg(8.0, 11.0, 0.3, 0.01, 0.7, 0.02), "free": _agg(9.57, 12.69, 0.0, 0.0, 0.48, 0.0)}
            job.out.mkdir(parents=True)
            (job.out / "evaluation.json").write_text(json.dumps({
                "format": "plmd-evaluation", "format_version": 2, "config": {"data": "data-h60", "split": "val"},
                "dataset": {"root": "data-h60", "split": "val", "pairs": 456}, "aggregate": agg, "records": [],
                "provenance": {"scene_set": "h60:val", "models": {"plmd": {
                    "checkpoint": ckpt, "checkpoint_sha256": shas[job.item], "model": model}}}}))
        elif job.kind == "navigate":
            a = job.argv
            ckpt = a[a.index("--plmd") + 1]
            model = json.loads((Path(ckpt) / "config.json").read_text())["model"]
            write_nav(base, job.out.relative_to(base).as_posix(), a[a.index("--task") + 1], a[a.index("--strategy") + 1],
                      n=50, plmd={"checkpoint": ckpt, "checkpoint_sha256": shas[Path(ckpt).name], "model": model,
                                  "steps": 25, "goal": a[a.index("--plmd-goal") + 1],
                                  "belief": a[a.index("--plmd-belief") + 1], "clustering": "--no-clustering" not in a,
                                  "image_replacement": "--image-replacement" in a})


TABLES = ("ablations", "diffusion", "network")


def test_the_report_plans_nothing_once_every_cell_of_the_queue_has_a_record(q, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = tmp_path / "runs" / "budget"
    names = [i[0] for i in q.ITEMS if i[2] is not None]
    shas = {name: f"{k + 1:x}" * 64 for k, name in enumerate(names)}
    n = q.BUDGET["steps_per_network"]
    ref = base / "ckpt" / "plmd-budget"
    write_checkpoint(ref, sha=shas["plmd-budget"], default_steps=25, training=stages(obstacle=n, semantic=n))
    cfg = ReportConfig(runs=str(base), checkpoint=str(ref))
    # Nothing but the reference yet: the plan trains every model row on its budget and recipe.
    report = build_report("ablations", cfg)
    trains = [j.shell() for j in make_plan(report, cfg).jobs if j.kind == "train"]
    assert len(trains) == 2 and all(f"--steps {2 * n} --arch deep" in t and "--head categorical" in t
                                    and "--default-steps 25" in t for t in trains)
    assert any(j.argv[:4] == ["plmd", "evaluate", "--data", "data-h60"] for j in make_plan(report, cfg).jobs)

    write_queue_records(q, base, shas)
    for table in TABLES:
        report = build_report(table, cfg)
        [t] = report.tables
        missing = [t.cell_name(r, c) for r, c, cell in t.cells() if cell.need is not None]
        assert missing == [], (table, missing)
        assert make_plan(report, cfg).jobs == [], table
        assert not report.warnings, report.warnings
    [t3] = build_report("ablations", cfg).tables
    rows = {r.labels[0]: r for r in t3.rows}
    assert rows["(Diffusion) w/o G_phi"].cells["mron_sr"].source.checkpoint == shas["ir-sde"]
    assert rows["w/o Obstacle Map"].cells["iin_psnr"].source.checkpoint == shas["no-obstacle"]
    assert rows["w/o Clustering"].cells["on_sr"].source.rel == "nav/on-prior-plmd-budget-nocluster"
    assert rows["PLMD"].cells["on_sr"].source.checkpoint == shas["plmd-budget"]
    assert any(f"(Diffusion) w/o G_phi {2 * n:,}" in note and f"PLMD {n:,} + {n:,}: the same for every row" in note
               for note in t3.notes)

    # Against a default trained longer, outside the runs folder (the shipped model's case): unequal.
    long = tmp_path / "long"
    write_checkpoint(long, sha="f" * 64, default_steps=25, training=TRAINING)
    model = json.loads((long / "config.json").read_text())["model"]
    write_nav(base, "nav/mron-mcoconav-long", "mron", "mcoconav", n=50, plmd={
        "checkpoint": str(long), "checkpoint_sha256": "f" * 64, "model": model, "steps": 25})
    [d] = build_report("diffusion", ReportConfig(runs=str(base), checkpoint=str(long))).tables
    assert d.rows[2].cells["sr"].source.checkpoint == "f" * 64
    assert any(f"IR-SDE {2 * n:,}; StrDiffusion {n:,} + {n:,}; PLMD 7,000 + 4,500: unequal ({2 * n:,} vs 11,500 updates)" in note
               and "scripts/variant_queue.py" in note for note in d.notes), d.notes
