"""`plmd report gain`: paired differences of a plug-in against its strategy on the same episodes."""

import json

import pytest

from plmd_cli.report.tables.gain import mcnemar_p, paired_difference
from tests.report.fixture_runs import write_checkpoint, write_nav


def _set_episodes(folder, successes, spl=0.5, skipped=()):
    eps = [{"episode_id": f"ep{i:03d}", "success": bool(s), "spl": spl if s else 0.0, "wall_s": 10.0,
            "plmd_s": 1.0, "steps": 100} for i, s in enumerate(successes)]
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in eps))
    if skipped:
        run = json.loads((folder / "run.json").read_text())
        run["skipped"] = [{"episode_id": e, "skipped": "no tv seen from floor"} for e in skipped]
        (folder / "run.json").write_text(json.dumps(run))


def test_the_paired_difference_and_its_interval():
    d, lo, hi = paired_difference([1, 1, 1, 1, 0, 1, 1, 1], [0, 1, 0, 1, 0, 0, 1, 0])
    assert d == pytest.approx(0.5) and 0.1 <= lo < d < hi <= 0.9
    assert paired_difference([1, 0, 1], [1, 0, 1]) == (0.0, 0.0, 0.0)
    # 6 wins, 0 losses: p = 2 * 0.5^6
    assert mcnemar_p([True] * 6 + [False] * 4, [False] * 6 + [False] * 4) == pytest.approx(2 / 64)
    assert mcnemar_p([True, False], [True, False]) == 1.0


def test_the_gain_table_pairs_runs_by_episode(tmp_path, cli):
    root = tmp_path
    write_checkpoint(root / "ckpt" / "plmd")
    runs = root / "runs"
    base = write_nav(runs, "fbe", "on", "fbe")
    first = write_nav(runs, "fbe-plmd", "on", "fbe", plmd={"goal": "frontier", "belief": "first-step", "diffuse": [25, 25]})
    chain = write_nav(runs, "fbe-plmd-chain", "on", "fbe", plmd={})
    oracle = write_nav(runs, "oracle", "on", "oracle-map")
    control = write_nav(runs, "fbe-uniform", "on", "fbe", plmd={"goal": "frontier", "belief": "uniform", "diffuse": [25, 25]})
    _set_episodes(control, [1, 1, 0, 1, 0, 1, 0, 0, 1, 0])  # 0.5: the rule alone buys one of the three wins
    _set_episodes(base, [1, 0, 0, 1, 0, 1, 0, 0, 1, 0])  # 0.4
    _set_episodes(first, [1, 1, 1, 1, 0, 1, 0, 1, 1, 0], skipped=("ep010",))  # 0.7: 3 wins, 0 losses
    _set_episodes(chain, [1, 0, 0, 1, 0, 1, 0, 0, 0, 0])  # 0.3: 1 loss
    _set_episodes(oracle, [1] * 10)
    r = cli("report", "gain", "--runs", runs, "--checkpoint", root / "ckpt" / "plmd", "-f", "json")
    assert r.code == 0, r.err
    (table,) = json.loads(r.out)["tables"]
    rows = {row["labels"][1].strip(): row["cells"] for row in table["rows"]}
    assert set(rows) == {"FBE", "+ PLMD (first step, frontier)", "+ PLMD (chain, candidate)", "GT label maps",
                         "+ uniform belief (control, frontier)"}
    fr = rows["+ PLMD (first step, frontier)"]
    assert fr["dsr"]["value"] == pytest.approx(0.3) and fr["dsr"]["n"] == 10
    lo, hi = fr["dsr"]["ci95"]
    assert 0.0 <= lo < 0.3 < hi
    assert fr["p"]["value"] == pytest.approx(2 / 8)
    assert fr["gap"]["value"] == pytest.approx(0.3 / 0.6)
    assert fr["skipped"]["value"] == 1
    assert fr["share"]["value"] == pytest.approx(0.1)
    assert fr["dsr_control"]["value"] == pytest.approx(0.2) and fr["dsr_control"]["n"] == 10  # what the model adds
    assert rows["+ PLMD (chain, candidate)"]["dsr_control"]["value"] is None  # no control with its goal rule
    ch = rows["+ PLMD (chain, candidate)"]
    assert ch["dsr"]["value"] == pytest.approx(-0.1) and ch["gap"]["value"] == pytest.approx(-0.1 / 0.6, abs=1e-5)


def test_the_uniform_control_pairs_only_with_runs_of_its_goal_rule_and_schedule(tmp_path):
    from plmd_cli.report.build import ReportConfig, build_report

    write_checkpoint(tmp_path / "ckpt" / "plmd")
    runs = tmp_path / "runs"
    frontier = {"goal": "frontier", "belief": "first-step", "diffuse": [25, 25]}
    for name, plmd in (("fbe", None), ("fbe-plmd", frontier), ("fbe-uniform", frontier | {"belief": "uniform"}),
                       ("fbe-plmd-chain", frontier | {"belief": "chain", "diffuse": [100, 50]}),
                       ("fbe-plmd-late", frontier | {"diffuse": [100, 50]})):
        folder = write_nav(runs, name, "on", "fbe", plmd=plmd)
        _set_episodes(folder, [1, 0] * 5 if plmd is None or name == "fbe-plmd-late" else [1, 1] * 5)
    (table,) = build_report("gain", ReportConfig(runs=str(runs), checkpoint=str(tmp_path / "ckpt" / "plmd"))).tables
    rows = {row.labels[1].strip(): row.cells for row in table.rows}
    assert rows["+ PLMD (first step, frontier)"]["dsr_control"].value == 0.0  # the same schedule as the control
    # At the chain's default schedule (and at 100,50 with the first step) no control ran: no cell.
    assert "dsr_control" not in rows["+ PLMD (chain, frontier)"]
    assert "dsr_control" not in rows["+ PLMD (first step, frontier, @100,50)"]
    # Rows that differ only in the belief: the chain against the first step at the same schedule.
    chain = rows["+ PLMD (chain, frontier)"]
    assert chain["dsr_first"].value == 0.5 and chain["dsr_first"].n == 10  # 5 wins over the first step at 100,50
    assert "dsr_first" not in rows["+ PLMD (first step, frontier)"]  # the first step itself
    # The first step at 100,50 against the first step at the default 25,25: only the schedule differs.
    assert rows["+ PLMD (first step, frontier, @100,50)"]["dsr_first"].value == -0.5
    assert "dsr_first" not in rows["+ uniform belief (control, frontier)"]
