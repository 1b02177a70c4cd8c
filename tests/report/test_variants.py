"""`plmd report variants`: every model paired with the reference, on maps and on episodes."""

import json
from pathlib import Path

import pytest

from plmd_cli.report.build import ReportConfig, build_report
from tests.report.fixture_runs import SHA_DEFAULT, SHA_IRSDE, _write, write_checkpoint, write_nav
from tests.report.test_gain import _set_episodes


def _evaluation(folder: Path, checkpoint: str, sha: str, variant: str, rows: list[dict]) -> None:
    _write(folder / "evaluation.json", {
        "format": "plmd-evaluation", "format_version": 2, "config": {"data": "data/h60", "split": "val", "steps": 25},
        "variants": ["plmd", "plmd_mode"], "dataset": {"root": "data/h60", "split": "val", "pairs": len(rows)},
        "aggregate": {"plmd": {"pairs": len(rows)}, "plmd_mode": {"pairs": len(rows)}}, "records": rows,
        "provenance": {"command": ["plmd", "evaluate"], "plmd_version": "0.1.0", "machine": {"node": "box"}, "device": "cpu",
                       "scene_set": "houses", "dataset_manifest_sha256": "m1",
                       "models": {"plmd": {"checkpoint": checkpoint, "checkpoint_sha256": sha,
                                           "model": {"variant": variant, "fusion": "spade", "T": 100}}}}})


def _pair(i: int, full: float, unknown: float, hit: bool) -> dict:
    return {"id": f"p{i}", "scene": f"house-{i // 2}",
            "variants": {"plmd": {"psnr_full": full}, "plmd_mode": {"psnr": unknown, "semantic_miou": 0.1,
                                                                    "goal_hits_prob": {"bed": hit}}}}


def test_maps_pair_each_model_with_the_reference_by_house(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("ckpt/plmd"), sha=SHA_DEFAULT)
    write_checkpoint(Path("ckpt/ir-sde"), variant="ir-sde", sha=SHA_IRSDE)
    _evaluation(Path("runs/eval-ref"), "ckpt/plmd", SHA_DEFAULT, "plmd", [_pair(i, 11.0, 8.0, True) for i in range(4)])
    # IR-SDE: 1 dB worse on house 0, 3 dB on house 1; misses the goal on house 1
    _evaluation(Path("runs/eval-irsde"), "ckpt/ir-sde", SHA_IRSDE, "ir-sde",
                [_pair(i, 10.0 if i < 2 else 8.0, 8.0, i < 2) for i in range(4)] + [_pair(9, 50.0, 50.0, True)])
    maps, nav = build_report("variants", ReportConfig(runs="runs", checkpoint="ckpt/plmd")).tables
    rows = {row.labels[1]: row.cells for row in maps.rows}
    assert list(rows) == ["plmd/spade/T100 (plmd, reference)", "ir-sde/T100 (ir-sde)"]
    ref, irsde = rows.values()
    assert "d_psnr_full" not in ref and ref["psnr_full"].value == 11.0
    d = irsde["d_psnr_full"]
    assert irsde["pairs"].value == 4  # p9 was scored by one record only
    assert (d.value, d.lo, d.hi, d.n) == (-2.0, -3.0, -1.0, 4)  # two houses: the interval spans their means
    assert irsde["d_psnr"].value == 0.0
    assert irsde["d_hit"].value == -0.5
    assert nav.notes  # no plug-in runs yet: said, not an empty table


def test_psnr_of_a_model_that_draws_no_floor_or_walls_is_marked_and_footnoted(tmp_path, monkeypatch):
    from plmd_cli.report.specs import MARK_CATEGORIES_ONLY

    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("ckpt/plmd"), sha=SHA_DEFAULT)
    _evaluation(Path("runs/eval-ref"), "ckpt/plmd", SHA_DEFAULT, "plmd", [_pair(i, 11.0, 8.0, True) for i in range(4)])
    _evaluation(Path("runs/eval-noobs"), "ckpt/no-obstacle", "b" * 64, "no-obstacle", [_pair(i, 11.0, 6.0, True) for i in range(4)])
    maps, _ = build_report("variants", ReportConfig(runs="runs", checkpoint="ckpt/plmd")).tables
    ref, noobs = (row.cells for row in maps.rows)
    assert all(MARK_CATEGORIES_ONLY in noobs[k].marks for k in ("psnr_full", "d_psnr_full", "psnr", "d_psnr"))
    assert MARK_CATEGORIES_ONLY not in noobs["miou"].marks and not any(MARK_CATEGORIES_ONLY in c.marks for c in ref.values())
    assert any(n.startswith(MARK_CATEGORIES_ONLY + " the model draws object categories only") for n in maps.notes)


def test_navigation_pairs_a_variant_with_the_reference_of_the_same_settings(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("ckpt/plmd"), sha=SHA_DEFAULT)
    runs = Path("runs")
    ref = write_nav(runs, "prior-plmd", "on", "prior", plmd={})
    other_rule = write_nav(runs, "prior-plmd-frontier", "on", "prior", plmd={"goal": "frontier"})
    irsde = write_nav(runs, "prior-irsde", "on", "prior", plmd={"checkpoint": "ckpt/ir-sde", "checkpoint_sha256": SHA_IRSDE,
                                                                  "model": {"variant": "ir-sde", "T": 100}})
    nocluster = write_nav(runs, "prior-plmd-nocluster", "on", "prior", plmd={"clustering": False})
    _set_episodes(ref, [1, 1, 1, 1, 0, 1, 0, 1, 1, 0])  # 0.7
    _set_episodes(other_rule, [0] * 10)  # another goal rule: not the pair of the ir-sde run
    _set_episodes(irsde, [1, 0, 0, 1, 0, 1, 0, 0, 1, 0])  # 0.4: 3 losses
    _set_episodes(nocluster, [1, 1, 1, 1, 1, 1, 0, 1, 1, 0])  # 0.8: 1 win
    _, nav = build_report("variants", ReportConfig(runs="runs", checkpoint="ckpt/plmd")).tables
    labels = [row.labels[1] for row in nav.rows]
    # the base row, then what is compared with it; the frontier-rule run has no partner: not shown
    assert labels == ["PLMD (chain, candidate) [reference]", "  ir-sde (chain, candidate)",
                      "  PLMD (chain, candidate, no clustering) [reference]"]
    base, irsde, nocluster = (row.cells for row in nav.rows)
    assert "dsr" not in base and base["sr"].value == pytest.approx(0.7)
    assert irsde["dsr"].value == pytest.approx(-0.3) and irsde["p"].value == pytest.approx(2 / 8)
    assert nocluster["dsr"].value == pytest.approx(0.1)


def test_the_variants_report_renders_through_the_cli(tmp_path, cli):
    write_checkpoint(tmp_path / "ckpt" / "plmd")
    runs = tmp_path / "runs"
    write_nav(runs, "prior-plmd", "on", "prior", plmd={})
    r = cli("report", "variants", "--runs", runs, "--checkpoint", tmp_path / "ckpt" / "plmd", "-f", "json")
    assert r.code == 0, r.err
    names = [t["name"] for t in json.loads(r.out)["tables"]]
    assert names == ["variants", "variants-navigation"]


def test_a_slimmed_record_gives_the_same_variants_table(tmp_path, monkeypatch):
    import subprocess
    import sys

    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("ckpt/plmd"), sha=SHA_DEFAULT)
    write_checkpoint(Path("ckpt/ir-sde"), variant="ir-sde", sha=SHA_IRSDE)
    rows = [_pair(i, 11.0 + i / 7, 8.0 - i / 9, i % 3 == 0) for i in range(6)]
    for r in rows:  # what evaluate writes besides: other variants and metrics the table does not read
        r["variants"]["free"] = {"psnr": 9.0, "boundary_f1": 0.5}
        r["variants"]["plmd_mode"]["obstacle_iou"] = 0.3
    _evaluation(Path("full/eval-ref"), "ckpt/plmd", SHA_DEFAULT, "plmd", rows)
    _evaluation(Path("full/eval-irsde"), "ckpt/ir-sde", SHA_IRSDE, "ir-sde", [_pair(i, 10.5, 8.5, True) for i in range(6)])
    script = Path(__file__).resolve().parents[2] / "scripts" / "slim_evaluation.py"
    for name in ("eval-ref", "eval-irsde"):
        subprocess.run([sys.executable, script, "--for", "variants", f"full/{name}", f"slim/{name}"], check=True,
                       capture_output=True)
    assert "boundary_f1" not in Path("slim/eval-ref/evaluation.json").read_text()

    def cells(runs):  # to 3 decimals: the slim copy rounds every float to 4
        (maps, _) = build_report("variants", ReportConfig(runs=runs, checkpoint="ckpt/plmd")).tables
        r3 = lambda x: round(x, 3) if isinstance(x, float) else x  # noqa: E731
        return [(row.labels[1], {k: (r3(c.value), r3(c.lo), r3(c.hi), c.n) for k, c in row.cells.items()})
                for row in maps.rows]

    full = cells("full")
    assert len(full) == 2 and cells("slim") == full


def test_a_run_whose_checkpoint_folder_is_gone_still_fills_the_ablation_row_at_its_usual_steps(tmp_path, monkeypatch):
    # A fresh clone of experiments/variants: the runs' checkpoint folders (runs/budget/ckpt/...) are
    # not there, only the reference's config.json; the run's own record says what it used.
    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("ckpt/plmd"), sha=SHA_DEFAULT, default_steps=25)
    recorded = {"variant": "plmd", "fusion": "spade", "T": 100, "default_steps": 25}
    write_nav(Path("runs"), "on-prior-plmd", "on", "prior",
              plmd={"checkpoint": "gone/plmd", "steps": 25, "model": recorded, "goal": "candidate", "belief": "chain"})
    [table] = build_report("ablations", ReportConfig(runs="runs", checkpoint="ckpt/plmd")).tables
    plmd = next(row.cells for row in table.rows if row.labels == ("PLMD",))
    assert plmd["on_sr"].n == 10  # at T=100 steps it would be another setting: "--"
