"""`plmd report`: records, cells, warnings, --plan / --run and the CLI, on small fixture folders."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from plmd_cli.core.errors import PlmdError
from plmd_cli.report.build import ReportConfig, build_report
from plmd_cli.report.cells import wilson
from plmd_cli.report.plan import make_plan, render_plan, run_plan
from plmd_cli.report.tables import TABLES
from tests.report.fixture_runs import SHA_DEFAULT, TRAINING, build_runs, write_checkpoint, write_evaluations, write_nav

CFG = ReportConfig(runs="runs", checkpoint="ckpt/plmd")


@pytest.fixture
def root(tmp_path, monkeypatch):
    """The full fixture, with the working folder at its root (as the records expect)."""
    build_runs(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def bare(tmp_path, monkeypatch):
    """Only the default checkpoint and an empty runs folder."""
    write_checkpoint(tmp_path / "ckpt" / "plmd")
    (tmp_path / "runs").mkdir()
    monkeypatch.chdir(tmp_path)
    return tmp_path


def cell(report, row_label: str, key: str, table: int = 0):
    row = next(r for r in report.tables[table].rows if r.labels[0] == row_label)
    return row.cells[key]


# ---- statistics ----------------------------------------------------------------------------------


def test_wilson_interval_matches_the_textbook_values():
    lo, hi = wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    lo, hi = wilson(0, 10)  # the Wald interval would collapse to [0, 0]
    assert lo == 0.0 and round(hi, 4) == 0.2775
    lo, hi = wilson(10, 10)
    assert round(lo, 4) == 0.7225 and hi == 1.0


def test_sr_cells_carry_n_and_a_wilson_interval(root):
    report = build_report("main", CFG)
    c = cell(report, "Prior (L3MVN) + PLMD", "on0_sr")
    eps = [json.loads(x) for x in (root / "runs/nav-on-prior-plmd/episodes.jsonl").read_text().splitlines()]
    k = sum(e["success"] for e in eps)
    assert c.n == len(eps) == 10 and c.value == k / 10
    assert (c.lo, c.hi) == pytest.approx(wilson(k, 10))
    spl = cell(report, "Prior (L3MVN) + PLMD", "on0_spl")
    assert spl.value == pytest.approx(np.mean([e["spl"] for e in eps])) and spl.lo is None


# ---- records -------------------------------------------------------------------------------------


def test_corrupt_and_foreign_records_are_skipped_with_a_warning_naming_the_file(root):
    report = build_report("main", CFG)
    assert any("runs/broken/run.json" in w and "not readable JSON" in w for w in report.warnings)
    assert any("runs/foreign/evaluation.json" in w and "someone-elses-eval" in w for w in report.warnings)


def test_a_bad_episode_line_skips_that_run_and_a_torn_last_line_is_ignored(root):
    bad = root / "runs/nav-on-fbe/episodes.jsonl"
    lines = bad.read_text().splitlines()
    bad.write_text("\n".join(lines[:3] + ["{not json"] + lines[3:]) + "\n")
    torn = root / "runs/nav-on-prior/episodes.jsonl"
    torn.write_text(torn.read_text() + '{"episode_id": "ep999", "succ')
    report = build_report("main", CFG)
    assert any("runs/nav-on-fbe/run.json" in w and "episodes.jsonl line 4 is not JSON" in w for w in report.warnings)
    assert cell(report, "FBE", "on0_sr").missing
    assert cell(report, "Prior (L3MVN)", "on0_sr").n == 10  # the torn write of a killed run does not count


def test_a_run_of_another_format_version_or_with_a_bad_success_value_is_skipped(root):
    doc = json.loads((root / "runs/nav-on-fbe/run.json").read_text())
    (root / "runs/nav-on-fbe/run.json").write_text(json.dumps({**doc, "format_version": 9}))
    ep = root / "runs/nav-on-prior/episodes.jsonl"
    ep.write_text(ep.read_text().replace('"success": 0', '"success": "no"', 1))
    warnings = build_report("main", CFG).warnings
    assert any("nav-on-fbe/run.json" in w and "format_version 9" in w for w in warnings)
    assert any("nav-on-prior/run.json" in w and "success 'no'" in w for w in warnings)


def test_format_1_evaluations_lack_newer_metrics_as_missing_cells_not_planned(bare):
    write_evaluations(bare / "runs")
    doc = json.loads((bare / "runs/eval-plmd/evaluation.json").read_text())
    # Strip it down to what today's writer (format 1) records.
    v1 = {"format": "plmd-evaluation", "format_version": 1, "config": {"checkpoint": "ckpt/plmd", "data": "data/h60"},
          "checkpoint_files": {"model.safetensors": SHA_DEFAULT}, "dataset": doc["dataset"],
          "aggregate": {v: {k: a for k, a in agg.items() if k not in ("accuracy", "goal_hit_rate_prob")}
                        for v, agg in doc["aggregate"].items() if v != "chance"}}
    (bare / "runs/eval-plmd/evaluation.json").write_text(json.dumps(v1))
    report = build_report("quality", CFG)
    assert cell(report, "PLMD", "psnr").value == 8.22
    assert cell(report, "PLMD", "accuracy").missing and cell(report, "PLMD", "accuracy").need is None
    assert cell(report, "chance (random in-house cell)", "goal_hit_rate").missing
    # Rescoring would change nothing; only the one-shot baseline, which no record has, is planned.
    evaluations = [j.shell() for j in make_plan(report, CFG).jobs if j.kind == "evaluate"]
    assert evaluations == ["plmd evaluate --data data/h60 --oneshot runs/ckpt-oneshot --variants oneshot --split val "
                           "--out runs/eval-oneshot"]


def test_the_quality_table_takes_val_pairs_over_a_larger_run_on_another_split(bare):
    # New houses scored as a train split (plmd collect --val-fraction 0) beside the val record: the
    # table is of held-out val pairs, so the larger run must not replace it.
    write_evaluations(bare / "runs")
    doc = json.loads((bare / "runs/eval-plmd/evaluation.json").read_text())
    doc["dataset"] = {**doc["dataset"], "root": "data/new24", "split": "train", "pairs": 90}
    doc["config"] = {**doc["config"], "split": "train"}
    doc["provenance"] = {**doc["provenance"], "scene_set": "new24:train"}
    doc["aggregate"] = {v: {**a, "psnr": 1.0} for v, a in doc["aggregate"].items()}
    (bare / "runs/eval-new24").mkdir()
    (bare / "runs/eval-new24/evaluation.json").write_text(json.dumps(doc))
    report = build_report("quality", CFG)
    assert cell(report, "PLMD", "psnr").value == 8.22 and cell(report, "unknown filled as free", "psnr").value == 9.57


@pytest.mark.parametrize("setting, said", [({"obstacle_threshold": 0.25}, "obstacle where P >= 0.25"),
                                           ({"views": 8}, "beliefs over 8 views")])
def test_the_quality_table_takes_the_plain_maps_over_a_larger_run_read_otherwise(bare, setting, said):
    write_evaluations(bare / "runs")
    doc = json.loads((bare / "runs/eval-plmd/evaluation.json").read_text())
    doc["config"] = {**doc["config"], **setting}
    doc["dataset"] = {**doc["dataset"], "pairs": 90}
    doc["aggregate"] = {v: {**a, "obstacle_iou": 0.9} for v, a in doc["aggregate"].items()}
    (bare / "runs/eval-thr").mkdir()
    (bare / "runs/eval-thr/evaluation.json").write_text(json.dumps(doc))
    assert cell(build_report("quality", CFG), "PLMD, posterior mode", "obstacle_iou").value == 0.31
    (bare / "runs/eval-plmd/evaluation.json").unlink()  # alone, it is shown, and says how it decided
    c = cell(build_report("quality", CFG), "PLMD, posterior mode", "obstacle_iou")
    assert c.value == 0.9 and said in c.source.settings


def test_shards_of_one_run_are_merged_episode_by_episode(bare):
    runs = bare / "runs"
    write_nav(runs, "nav-iin-iin/shard-0-of-2", "iin", "iin", n=6, shard=(0, 2))
    write_nav(runs, "nav-iin-iin/shard-1-of-2", "iin", "iin", n=6, shard=(1, 2), first_id=100)
    c = cell(build_report("main", CFG), "IIN (IEVE)", "iin0_sr")
    assert c.n == 12 and not c.partial and c.source.rel == "nav-iin-iin/shard-0-of-2+nav-iin-iin/shard-1-of-2"


def test_a_missing_shard_is_partial_and_planned_with_its_shard(bare):
    write_nav(bare / "runs", "nav-iin-iin/shard-0-of-3", "iin", "iin", n=4, shard=(0, 3))
    report = build_report("main", CFG)
    c = cell(report, "IIN (IEVE)", "iin0_sr")
    assert c.partial and c.n == 4
    shells = [j.shell() for j in make_plan(report, CFG).jobs if "--task iin --strategy iin --out" in j.shell()]
    assert shells == [f"plmd navigate --task iin --strategy iin --out runs/nav-iin-iin --shard {i}/3"
                      for i in (1, 2)]


# ---- provenance warnings and marks ---------------------------------------------------------------


def test_mixed_checkpoints_warn(root):
    report = build_report("main", CFG)
    (w,) = [w for w in report.tables[0].warnings if "checkpoint" in w]
    assert "plmd/spade/T100 come from 2 checkpoint(s)" in w and "bbbbbbbbbbbb" in w and "aaaaaaaaaaaa" in w
    assert "the default checkpoint is aaaaaaaaaaaa" in w


def test_mixed_scene_sets_and_episode_files_warn(root):
    write_nav(root / "runs", "nav-iin-iin-plmd-nocluster", "iin", "iin", plmd={"clustering": False},
              scene_set="other-houses")
    write_nav(root / "runs", "nav-mron-mcoconav-plmd-nocluster", "mron", "mcoconav", plmd={"clustering": False},
              episodes_sha="9" * 64)
    warnings = build_report("ablations", CFG).tables[0].warnings
    assert any("2 scene sets" in w and "other-houses" in w and "heldout-houses" in w for w in warnings)
    assert any("MRON cells compare different episode files" in w and "999999999999" in w for w in warnings)


def test_runs_with_other_task_settings_are_not_merged_and_warn(root):
    write_nav(root / "runs", "nav-iin-iin-short", "iin", "iin", max_steps=60, first_id=500)
    report = build_report("main", CFG)
    assert cell(report, "IIN (IEVE)", "iin0_sr").n == 10  # not merged into the 500-step run
    assert any("other run(s) also match" in n for n in report.notes)
    # With more episodes the short run wins the cell, and the table warns that its rows differ.
    write_nav(root / "runs", "nav-iin-iin-short", "iin", "iin", n=20, max_steps=60, first_id=500)
    warnings = build_report("steps", CFG).tables[0].warnings
    assert any("ran with different settings: max_steps=500" in w and "max_steps=60" in w for w in warnings)


def test_times_from_different_machines_warn(root):
    write_nav(root / "runs", "nav-iin-iin-plmd-fusion-attention", "iin", "iin", machine="box-b", plmd={
        "checkpoint": "runs/gone", "checkpoint_sha256": "7" * 64,
        "model": {"variant": "plmd", "fusion": "attention", "T": 100}})
    warnings = build_report("network", CFG).tables[0].warnings
    assert any("2 machines" in w and "box-b" in w for w in warnings)


def test_machines_of_one_host_name_differ_by_their_cpu(root):
    """Every VM here is called "vm", but one session's CPU times 3-5x another's."""
    write_nav(root / "runs", "nav-iin-iin-plmd-fusion-attention", "iin", "iin",
              machine={"node": "box-a", "cpu_model": "AMD EPYC"},
              plmd={"checkpoint": "runs/gone", "checkpoint_sha256": "7" * 64,
                    "model": {"variant": "plmd", "fusion": "attention", "T": 100}})
    warnings = build_report("network", CFG).tables[0].warnings
    assert any("2 machines" in w and "box-a (AMD EPYC)" in w for w in warnings)


def test_marks_say_where_a_model_came_from(root):
    net = build_report("network", CFG)
    assert "\u2021" in cell(net, "CNN Fusion", "sr").marks  # its folder now holds other weights
    steps = build_report("steps", CFG)
    assert "\u2020" in cell(steps, "50", "sr").marks  # folder gone: the record's word
    assert "\u00a7" in cell(steps, "25", "sr").marks  # default model sampled with 25 steps
    assert cell(steps, "25", "sr").need is not None  # ... and the trained T = 25 model is still planned
    assert any(n.startswith("\u00a7") for n in steps.tables[0].notes)


def test_a_run_folder_gone_but_shipped_under_checkpoints_is_read_from_there(root):
    # The T = 50 run's folder (runs/ckpt-T50) is gone; its weights were copied to checkpoints/ to ship.
    write_checkpoint(root / "checkpoints" / "plmd-t50", T=50, sha="f" * 64)
    write_checkpoint(root / "checkpoints" / "other", sha="9" * 64)
    c = cell(build_report("steps", CFG), "50", "sr")
    assert "\u2020" not in c.marks and "\u2021" not in c.marks


def test_steps_rows_are_sampled_with_T_steps_so_a_default_steps_model_fills_only_its_steps_row(bare):
    # The default model: trained with T = 100, sampled with 25 steps unless told.
    recipe = {**TRAINING, "train_config": {**TRAINING["train_config"], "default_steps": 25}}
    write_checkpoint(bare / "ckpt" / "plmd", training=recipe, default_steps=25)
    write_nav(bare / "runs", "nav-iin-iin-plmd", "iin", "iin", p=0.7, plmd={})  # its usual 25 steps
    steps = build_report("steps", CFG)
    assert cell(steps, "100", "sr").missing  # not a T = 100 sampling run
    assert cell(steps, "25", "sr").n == 10 and "\u00a7" in cell(steps, "25", "sr").marks
    shells = [j.shell() for j in make_plan(steps, CFG, available={"navigate", "train"}).jobs]
    assert any("--plmd ckpt/plmd --diffuse-steps 100 " in s for s in shells)
    # Ablation checkpoints inherit the default's sampling steps, so other tables compare like with like.
    trains = [s for s in shells if s.startswith("plmd train")]  # the T = 200, 150, ... checkpoints
    assert trains and all("--default-steps 25" in s for s in trains)


def test_an_unfinished_run_is_shown_with_its_n_and_planned_to_finish(root):
    report = build_report("ablations", CFG)
    c = cell(report, "Image Replacement", "mron_sr")
    assert c.partial and c.n == 6
    jobs = [j for j in make_plan(report, CFG).jobs if "nav-mron-mcoconav-plmd-imgrep" in j.shell()]
    # Its recorded command, as a user types it (the record holds the full path of the plmd script),
    # with the plug-in settings the command left to their defaults spelled out from run.json: a
    # default that changed since cannot make the rerun differ from the record.
    assert [j.shell() for j in jobs] == ["plmd navigate --task mron --strategy mcoconav --out runs/nav-mron-mcoconav-plmd-imgrep "
                                         "--plmd-goal candidate --plmd-belief chain"]
    assert "6 of 10" in jobs[0].note


def test_a_recorded_command_keeps_the_plugin_flags_it_gave_and_gains_the_ones_it_left_to_defaults():
    from plmd_cli.report.records import Assist, explicit_plugin

    assist = Assist(None, None, None, True, False, None, goal="frontier", belief="first-step")
    typed = ("plmd", "navigate", "--plmd", "--plmd-goal=frontier")
    assert explicit_plugin(typed, assist) == (*typed, "--plmd-belief", "first-step")
    full = ("plmd", "navigate", "--plmd", "--plmd-goal", "frontier", "--plmd-belief", "first-step")
    assert explicit_plugin(full, assist) == full
    assert explicit_plugin(("plmd", "navigate"), None) == ("plmd", "navigate")  # no plug-in, nothing added


# ---- --plan and --run ----------------------------------------------------------------------------


def test_plan_on_no_records_lists_every_cell_of_table_3(bare):
    report = build_report("ablations", CFG)
    cells = [c for _, _, c in report.tables[0].cells()]
    assert all(c.missing for c in cells)
    planned = [c for c in cells if c.need is not None]
    # Image replacement on IIN is "--" in the paper: its SR and SPL are not planned (its PSNR is the model's).
    assert len(planned) == len(cells) - 2
    plan = make_plan(report, CFG, available={"navigate", "evaluate", "train"})
    shells = [j.shell() for j in plan.jobs]
    assert [j.kind for j in plan.jobs] == sorted((j.kind for j in plan.jobs), key=["train", "evaluate", "benchmark", "navigate"].index)
    assert ("plmd train --data data/h60 --out runs/ckpt-ir-sde --variant ir-sde --stage semantic --steps 11500 "
            "--lr 0.0005 --supervision truth") in shells
    assert ("plmd train --data data/h60 --out runs/ckpt-no-obstacle --variant no-obstacle --stage semantic "
            "--steps 11500 --lr 0.0005 --supervision truth") in shells
    assert "plmd evaluate --data data/h60 --checkpoint ckpt/plmd --split val --out runs/eval-plmd" in shells
    assert "plmd evaluate --data data/h60 --checkpoint runs/ckpt-ir-sde --split val --out runs/eval-ir-sde" in shells
    paper = "--plmd-goal candidate --plmd-belief chain"  # the paper's plug-in, not navigate's default
    assert ("plmd navigate --task on --strategy prior --num-episodes 50 --plmd ckpt/plmd --no-clustering "
            f"{paper} --seed 0 --out runs/nav-on-prior-plmd-nocluster") in shells
    assert ("plmd navigate --task mron --strategy mcoconav --num-episodes 50 --plmd runs/ckpt-ir-sde "
            f"{paper} --seed 0 --out runs/nav-mron-mcoconav-plmd-ir-sde") in shells
    assert not any("--image-replacement" in s and "--task iin" in s for s in shells)
    assert len(plan.jobs) == 2 + 3 + 5 * 3 - 1  # train, evaluate, navigate (no IIN image replacement)
    filled = {f for j in plan.jobs for f in j.fills}
    assert len(filled) == len(planned)
    text = render_plan(plan, "plmd report ablations")
    assert "budget: 11,500 steps of its one network = the default's 7,000 + 4,500" in text


def test_plan_trains_two_network_variants_stage_by_stage_and_resumes_a_begun_one(bare):
    report = build_report("network", CFG)
    jobs = [j for j in make_plan(report, CFG).jobs if j.kind == "train"]
    cnn = [j.shell() for j in jobs if "ckpt-fusion-cnn" in j.shell()]
    assert cnn == ["plmd train --data data/h60 --out runs/ckpt-fusion-cnn --fusion cnn --stage obstacle --steps 7000 "
                   "--lr 0.0005 --supervision truth",
                   "plmd train --data data/h60 --out runs/ckpt-fusion-cnn --fusion cnn --stage semantic --steps 4500 "
                   "--lr 0.0005 --supervision truth"]
    # Interrupted after its obstacle stage and 1,000 semantic steps: only the semantic stage, resumed.
    write_checkpoint(bare / "runs/ckpt-fusion-cnn", fusion="cnn", sha="9" * 64, training={
        "stages": {"obstacle": {"done": True, "steps_done": 7000}, "semantic": {"done": False, "steps_done": 1000}}})
    cnn = [j.shell() for j in make_plan(build_report("network", CFG), CFG).jobs if "ckpt-fusion-cnn" in j.shell()]
    assert cnn[0].endswith("--stage semantic --steps 4500 --lr 0.0005 --supervision truth --resume")
    assert len([c for c in cnn if c.startswith("plmd train")]) == 1


def test_plan_uses_an_existing_episodes_file_and_marks_what_cannot_run_yet(root):
    report = build_report("frequency", CFG)
    plan = make_plan(report, CFG, available={"train", "evaluate"}, only=("navigate",))
    assert plan.jobs and all(j.kind == "navigate" for j in plan.jobs)
    assert all("--episodes episodes/" in j.shell() or j.note.startswith("finishes") for j in plan.jobs)
    assert all(not j.available and "issue 12" in j.why_unavailable for j in plan.jobs)
    assert "# plmd navigate" in render_plan(plan, "x")  # shown commented out


def test_run_executes_the_runnable_jobs_in_order_and_stops_at_a_failure(bare):
    report = build_report("memorization", CFG)
    plan = make_plan(report, CFG, available={"evaluate"})
    seen = []
    done = run_plan(plan, runner=lambda j: seen.append(j.argv) or 0, log=lambda _: None)
    assert seen == [["plmd", "evaluate", "--data", "data/h60", "--checkpoint", "ckpt/plmd", "--split", "val",
                     "--out", "runs/eval-plmd"]] and len(done) == 1
    with pytest.raises(PlmdError, match="failed with exit code 3.*rerun"):
        run_plan(plan, runner=lambda j: 3, log=lambda _: None)


def test_plan_and_episodes_options_reach_the_commands(bare):
    cfg = ReportConfig(runs="runs", checkpoint="ckpt/plmd", episodes=7, pairs=20, seed=3,
                       strategies=(("on", "fbe"),), data="data/other")
    shells = [j.shell() for j in make_plan(build_report("ablations", cfg), cfg).jobs]
    assert any(s.startswith("plmd navigate --task on --strategy fbe --num-episodes 7") and "--seed 3" in s for s in shells)
    assert any(s.startswith("plmd evaluate --data data/other") and s.endswith("--limit 20") for s in shells)


def test_goal_table_splits_hits_by_category_and_derives_them_for_older_records(bare):
    write_evaluations(bare / "runs")
    path = bare / "runs/eval-plmd/evaluation.json"
    doc = json.loads(path.read_text())
    # An evaluation written before the per-category aggregate: only its pairs hold the hits.
    hits = [{"bed": True, "tv": False}, {"bed": False}, {"tv": True}, {"bed": True}]
    doc["records"] = [{"id": f"p{i}", "variants": {"plmd": {"goal_hits": dict.fromkeys(h, False), "goal_hits_prob": h}}}
                      for i, h in enumerate(hits)]
    path.write_text(json.dumps(doc))
    report = build_report("goals", CFG)
    assert [c.key for c in report.tables[0].columns] == ["bed", "tv", "all"]
    bed = cell(report, "PLMD, probabilities", "bed")
    assert (bed.value, bed.n) == (pytest.approx(2 / 3), 3) and bed.lo < 2 / 3 < bed.hi
    assert cell(report, "PLMD, probabilities", "tv").value == 0.5
    assert cell(report, "PLMD, goal clusters of one sample", "bed").value == 0.0
    assert cell(report, "PLMD, probabilities", "all").value == 0.2  # the aggregate's own overall rate
    # A recorded per-category aggregate is used as it is.
    doc["aggregate"]["plmd"]["goal_hits_by_category"] = {"bed": {"trials": 10, "goal_hit_rate_prob": 0.9}}
    path.write_text(json.dumps(doc))
    report = build_report("goals", CFG)
    assert [c.key for c in report.tables[0].columns] == ["bed", "all"]
    assert cell(report, "PLMD, probabilities", "bed").n == 10


# ---- CLI -----------------------------------------------------------------------------------------


def test_cli_writes_the_same_table_as_the_golden(root, cli):
    code, _, err = cli("report", "ablations", "--checkpoint", "ckpt/plmd", "--format", "markdown", "--out", "t3.md")
    assert code == 0 and "wrote t3.md" in err
    golden = Path(__file__).parent / "golden" / "ablations.md"
    assert (root / "t3.md").read_text() == golden.read_text()
    assert "warning:" in err and "runs/broken/run.json" in err  # warnings also on stderr


def test_cli_json_and_plan_json(root, cli):
    code, out, _ = cli("report", "diffusion", "--checkpoint", "ckpt/plmd", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["tables"][0]["name"] == "diffusion"
    code, out, _ = cli("report", "diffusion", "--checkpoint", "ckpt/plmd", "--plan", "--json")
    jobs = json.loads(out)["jobs"]
    assert code == 0 and {j["kind"] for j in jobs} == {"train", "evaluate", "navigate"}
    assert all(j["fills"] for j in jobs)


def test_cli_plot_draws_figure_5(root, cli):
    code, _, _ = cli("report", "frequency", "--checkpoint", "ckpt/plmd", "--plot", "fig5.png", "--out", "f.md", "-f", "markdown")
    assert code == 0
    img = np.asarray(Image.open(root / "fig5.png").convert("RGB"))
    assert img.shape[0] > 300 and img.shape[1] > 1000
    blue = (np.abs(img.astype(int) - (31, 119, 180)).sum(axis=2) < 10).sum()
    assert blue > 200  # SR points were drawn
    first = (root / "fig5.png").read_bytes()
    cli("report", "frequency", "--checkpoint", "ckpt/plmd", "--plot", "fig5.png", "--out", "f.md", "-f", "markdown")
    assert (root / "fig5.png").read_bytes() == first  # deterministic


def _colour_pixels(img: np.ndarray, colour) -> int:
    return int((np.abs(img.astype(int) - colour).sum(axis=2) < 10).sum())


def test_cli_plot_draws_quality_bars_and_goal_heat_map(root, cli):
    report = build_report("quality", ReportConfig(runs="runs", checkpoint="ckpt/plmd"))
    plmd_rows = [r for r in report.tables[0].rows if r.labels[0].startswith("PLMD")
                 and not r.cells["psnr"].missing]
    code, _, _ = cli("report", "quality", "--checkpoint", "ckpt/plmd", "--plot", "q.png", "--out", "q.md", "-f", "markdown")
    assert code == 0
    img = np.asarray(Image.open(root / "q.png").convert("RGB"))
    assert img.shape[1] > 1000
    assert plmd_rows and _colour_pixels(img, (31, 119, 180)) > 100  # PLMD's bars are drawn in blue
    assert _colour_pixels(img, (150, 150, 150)) > 100  # and the baselines' in grey
    # a table with every value at zero draws no bar at all
    from plmd_cli.report.cells import Cell
    from plmd_cli.report.plot import quality_figure

    table = report.tables[0]
    for r in table.rows:
        r.cells.update({k: Cell(value=0.0) for k in r.cells if not r.cells[k].missing})
    assert _colour_pixels(quality_figure(table), (31, 119, 180)) == 0

    code, _, _ = cli("report", "all", "--checkpoint", "ckpt/plmd", "--plot", "fig.png", "--out", "all.md", "-f", "markdown")
    assert code == 0
    assert {p.name for p in root.glob("fig-*.png")} == {"fig-frequency.png", "fig-quality.png", "fig-goals.png"}
    # every goal-table cell with a rate is a block of its heat colour
    from plmd_cli.report.plot import _heat

    heat = np.asarray(Image.open(root / "fig-goals.png").convert("RGB"))
    goals = build_report("goals", ReportConfig(runs="runs", checkpoint="ckpt/plmd")).tables[0]
    rates = {c.value for r in goals.rows for c in r.cells.values() if not c.missing and 0.05 < c.value < 0.95}
    assert rates and all(_colour_pixels(heat, _heat(v)) > 100 for v in rates)


def test_cli_bad_input_is_one_sentence_and_exit_1(root, cli):
    for args, text in ((("report", "nope"), "unknown table 'nope'"),
                       (("report", "main", "--plot", "x.png"), "--plot draws the frequency, quality, goals tables"),
                       (("report", "main", "--format", "docx"), "--format must be one of"),
                       (("report", "main", "--runs", "missing"), "not a folder of run records"),
                       (("report", "main", "--plan", "--run"), "not both"),
                       (("report", "steps", "--task", "walk"), "--task must be one of"),
                       (("report", "main", "--only", "cook", "--plan"), "--only cook"),
                       (("report", "ablations", "--strategy", "on=mcoconav"), "--strategy mcoconav is for MRON")):
        code, _, err = cli(*args)
        assert code == 1 and text in err, (args, err)


def test_cli_lists_the_same_tables_as_the_registry():
    from plmd_cli.cli.commands.report import TABLE_NAMES

    assert list(TABLE_NAMES) == [*TABLES, "all"]


def test_all_renders_every_table_and_report_does_not_import_torch(root):
    report = build_report("all", CFG)
    names = list(TABLES)
    # tables that build two: efficiency (FLOPs, time share) and variants (maps, navigation)
    assert [t.name for t in report.tables] == [*names[: names.index("efficiency") + 1], "efficiency-time",
                                               *names[names.index("efficiency") + 1 :], "variants-navigation"]
    code = ("import sys; from plmd_cli.report.build import ReportConfig, build_report; "
            "build_report('all', ReportConfig(runs='runs', checkpoint='ckpt/plmd')); "
            "assert 'torch' not in sys.modules, 'torch imported'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root,
                          env={"PYTHONPATH": str(Path(__file__).resolve().parents[2]), "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr


def test_cli_run_executes_the_plan_and_reports_what_it_wrote(bare, cli):
    """--run end to end on the one job that is cheap here: a benchmark script that prints JSON."""
    script = bare / "benchmarks" / "complete.py"
    script.parent.mkdir()
    script.write_text("import json\nprint(json.dumps({'results': [{'arch': 'small', 'variant': 'plmd', 'resolution': 128, "
                      "'device': 'cpu', 'parameters': {'main': 1000000}, 'gflops_per_step': 2.0, "
                      "'latency_per_completion': {'100': {'median_s': 1.5}}}]}))\n")
    code, out, err = cli("report", "efficiency", "--checkpoint", "ckpt/plmd", "--run", "--only", "benchmark",
                         "-f", "markdown")
    assert code == 0, err
    assert "running: mkdir -p runs/bench-complete && python benchmarks/complete.py" in err
    assert json.loads((bare / "runs/bench-complete/benchmark.json").read_text())["results"][0]["gflops_per_step"] == 2.0
    row = next(line for line in out.splitlines() if line.startswith("| plmd | small @ 128 px"))
    assert "| 1.00 | 2.00 | 200.0 | 4.00 | 1.50 |" in row  # parameters, per step, per completion (x T), per nav step
    # The paper-sized row stays missing and planned: this fake script does not print it (the real one does).
    assert "| plmd | paper @ 256 px | -- |" in out


def test_evaluations_with_different_sampling_settings_warn(root):
    # The fixture's default model was scored with 25 sampling steps, the ir-sde one with its T = 100.
    warnings = build_report("diffusion", CFG).tables[0].warnings
    assert any("different settings" in w and "25 steps" in w and "100 steps" in w for w in warnings)
    shells = [j.shell() for j in make_plan(build_report("diffusion", CFG), CFG).jobs if j.kind == "evaluate"]
    assert shells == ["plmd evaluate --data data/h60 --checkpoint runs/ckpt-strdiffusion --split val "
                      "--out runs/eval-strdiffusion --steps 25"]  # planned to score like the default's


def test_the_layout_oracles_come_from_their_own_run_and_are_never_planned(bare):
    write_evaluations(bare / "runs")
    row = "layout oracle: the unseen rooms known"
    empty = cell(build_report("quality", CFG), row, "goal_hit_rate_prob")
    assert empty.value is None and empty.need is None  # asked for by name: no plan guesses a command
    doc = json.loads((bare / "runs/eval-plmd/evaluation.json").read_text())
    doc["aggregate"] = {"chance": doc["aggregate"]["chance"],
                        "layout_oracle": {"pairs": 40, "psnr": None, "goal_hit_rate": None, "goal_trials": 0,
                                          "goal_hit_rate_prob": 0.68, "goal_trials_prob": 30}}
    doc["variants"] = list(doc["aggregate"])
    doc["provenance"] = {**doc["provenance"], "models": {}}
    (bare / "runs/eval-oracles").mkdir()
    (bare / "runs/eval-oracles/evaluation.json").write_text(json.dumps(doc))
    report = build_report("quality", CFG)
    c = cell(report, row, "goal_hit_rate_prob")
    assert c.value == 0.68 and c.n == 30 and c.lo < 0.68 < c.hi
    assert cell(report, row, "psnr").value is None
    assert cell(report, "PLMD", "psnr").value == 8.22  # the model's rows still come from its own run
