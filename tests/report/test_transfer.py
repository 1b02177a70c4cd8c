"""`plmd report transfer`: models paired with free-fill, chance and the reference, per dataset."""

import json
from pathlib import Path

from plmd_cli.report.build import ReportConfig, build_report
from plmd_cli.report.tables.transfer import house_bootstrap
from tests.report.fixture_runs import SHA_DEFAULT, _write, write_checkpoint

SHA_BROAD = "f" * 64


def _evaluation(folder: Path, dataset: str, manifest: str, checkpoint: str, sha: str, rows: list[dict]) -> None:
    variants = sorted({v for r in rows for v in r["variants"]})
    _write(folder / "evaluation.json", {
        "format": "plmd-evaluation", "format_version": 2, "config": {"data": dataset, "split": "val", "steps": 25},
        "variants": variants, "dataset": {"root": dataset, "split": "val", "pairs": len(rows)},
        "aggregate": {v: {"pairs": len(rows)} for v in variants}, "records": rows,
        "provenance": {"command": ["plmd", "evaluate"], "plmd_version": "0.1.0", "machine": {"node": "box"}, "device": "cpu",
                       "scene_set": "houses", "dataset_manifest_sha256": manifest,
                       "models": {"plmd": {"checkpoint": checkpoint, "checkpoint_sha256": sha,
                                           "model": {"variant": "plmd", "fusion": "spade", "T": 100}}}}})


def _pair(pid: str, house: str, **variants) -> dict:
    if "plmd_mode" in variants:  # a model's record holds its sample too (evaluate's plmd variant)
        variants["plmd"] = {"psnr": 0.0}
    return {"id": pid, "scene": house, "variants": variants}


def test_each_set_pairs_models_with_free_fill_chance_and_the_reference(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_checkpoint(Path("runs/ckpt/plmd"), sha=SHA_DEFAULT)
    write_checkpoint(Path("runs/ckpt/broad"), sha=SHA_BROAD)
    houses = ["house-a", "house-a", "house-b", "house-b"]
    ref_rows = [_pair(f"p{i}", h, free={"psnr": 9.0}, chance={"goal_hits": {"bed": 0.25}},
                      plmd_mode={"psnr": 10.0, "semantic_miou": 0.2, "goal_hits_prob": {"bed": i % 2 == 0}})
                for i, h in enumerate(houses)]
    broad_rows = [_pair(f"p{i}", h, plmd_mode={"psnr": 11.0 + (i < 2), "semantic_miou": 0.3, "goal_hits_prob": {"bed": True}})
                  for i, h in enumerate(houses)]
    broad_rows.append(_pair("p9", "house-c", plmd_mode={"psnr": 50.0}))  # scored by one record only: left out
    _evaluation(Path("runs/eval-ref"), "data/loft", "m1", "ckpt/plmd", SHA_DEFAULT, ref_rows)
    _evaluation(Path("runs/eval-broad"), "data/loft", "m1", "ckpt/broad", SHA_BROAD, broad_rows)
    _evaluation(Path("runs/eval-other"), "data/h60", "m2", "ckpt/plmd", SHA_DEFAULT, ref_rows[:2])
    report = build_report("transfer", ReportConfig(runs="runs", checkpoint="runs/ckpt/plmd"))
    (table,) = report.tables
    rows = {row.labels: row.cells for row in table.rows}
    loft = {label: cells for (s, label), cells in rows.items() if s.startswith("data/loft (2 houses)")}
    assert set(loft) == {"unknown filled as free", "chance (random in-house cell)",
                         "PLMD plmd (reference), posterior mode", "PLMD broad, posterior mode"}
    ref, broad = loft["PLMD plmd (reference), posterior mode"], loft["PLMD broad, posterior mode"]
    assert ref["pairs"].value == 4 and ref["psnr"].value == 10.0
    assert (ref["d_psnr_free"].value, ref["d_psnr_free"].lo, ref["d_psnr_free"].hi) == (1.0, 1.0, 1.0)
    assert ref["d_hit_chance"].value == 0.25 and ref["d_hit_chance"].n == 4  # hits 0.5 against 0.25
    assert "d_psnr_ref" not in ref
    assert broad["d_psnr_ref"].value == 1.5 and broad["d_psnr_ref"].lo == 1.0 and broad["d_psnr_ref"].hi == 2.0
    assert broad["d_hit_ref"].value == 0.5 and broad["d_hit_chance"].value == 0.75
    assert any(s.startswith("data/h60 (1 houses)") for s, _ in rows)  # another dataset: a set of its own


def test_the_house_bootstrap_resamples_houses_not_pairs():
    # one house gains 4, three gain nothing: the mean is 1 and the interval reaches from 0 to 4 x its share
    diffs = [4.0] * 4 + [0.0] * 12
    houses = [f"h{i // 4}" for i in range(16)]
    mean, lo, hi = house_bootstrap(diffs, houses)
    assert mean == 1.0 and lo == 0.0 and 1.5 < hi <= 4.0
    assert house_bootstrap([], []) is None
