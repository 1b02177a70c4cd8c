"""`plmd collect` end to end on tiny settings: resume after SIGKILL, splits, bad input."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plmd_cli.data.collect import CollectConfig, SceneRef, collect, split_scenes
from plmd_cli.data.store import open_dataset
from tests.conftest import run_cli

TINY = ["--scenes", "2", "--steps", "30", "--every", "10", "--resolution", "32", "--seed", "1"]  # small houses 1, 2


def tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}



@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "data"
    r = run_cli("collect", *TINY, "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_dataset_is_valid_and_split_by_scene(reference):
    out, result = reference
    ds = open_dataset(out, verify=True)
    assert len(ds.records) > 0
    by_scene = {}
    for rec in ds.records:
        by_scene.setdefault(rec["scene"], set()).add(rec["split"])
    assert len(by_scene) == 2 and all(len(s) == 1 for s in by_scene.values())
    assert {next(iter(s)) for s in by_scene.values()} == {"train", "val"}
    pair = ds.load_pair(ds.records[0])
    assert pair.input.shape == pair.target.shape == pair.truth.shape == (32, 32)
    seen = pair.input != 0
    assert (pair.input[seen] == pair.target[seen]).all() and seen.sum() >= 100
    assert (out / "episodes" / "h0000_e00" / "truth.png").exists()


def test_sigkill_then_resume_is_byte_identical(reference, tmp_path):
    ref_out, _ = reference
    out = tmp_path / "data"
    cmd = [sys.executable, "-m", "plmd_cli", "collect", *TINY, "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shard = out / "episodes" / "h0000_e00" / "pairs.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and not shard.exists() and proc.poll() is None:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)  # the second episode is under way
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert shard.exists() and not (out / "dataset.json").exists()  # really killed mid-run
    r = run_cli("collect", *TINY, "--out", out)
    assert r.returncode == 0, r.stderr
    assert tree(out) == tree(ref_out)


def test_two_workers_match_one(reference, tmp_path):
    ref_out, _ = reference
    r = run_cli("collect", *TINY, "--out", tmp_path / "w2", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert tree(tmp_path / "w2") == tree(ref_out)


def test_split_never_shares_scenes():
    refs = [SceneRef(i, f"h{i:04d}", f"procedural:{i}", f"house_{i:04d}") for i in range(10)]
    split = split_scenes(refs, 0, 0.2)
    assert sorted(split.values()).count("val") == 2
    assert split_scenes(refs[:2], 0, 0.2) != {0: "train", 1: "train"}


@pytest.mark.parametrize("args,needle", [
    (["--scenes", "0"], "--scenes"),
    (["--every", "600"], "--every"),
    (["--resolution", "4"], "--resolution"),
    (["--semantics", "perfect"], "--semantics"),
    (["--augment", "0"], "--augment"),
    (["--workers", "0"], "--workers"),
    (["--palette", "nonexistent-palette"], "palette"),
])
def test_invalid_arguments_exit_1_with_one_sentence(tmp_path, cli, args, needle):
    code, _, err = cli("collect", "--out", tmp_path / "d", *args)
    assert code == 1 and needle in err and "Traceback" not in err


def test_unreadable_scene_folder_exits_1(tmp_path, cli):
    bad = tmp_path / "scenes"
    bad.mkdir()
    (bad / "broken.glb").write_bytes(b"this is not a mesh")
    for d in (bad, tmp_path / "missing", tmp_path / "empty"):
        (tmp_path / "empty").mkdir(exist_ok=True)
        code, _, err = cli("collect", "--scene-dir", d, "--out", tmp_path / "o", "--steps", "10", "--every", "5")
        assert code == 1, err
        assert "Traceback" not in err and "error" in err


def test_other_settings_in_the_same_folder_refused(reference, cli):
    out, _ = reference
    code, _, err = cli("collect", *TINY[:-2], "--seed", "4", "--out", out)
    assert code == 1 and "other settings" in err and "seed: 1 there, 4 here" in " ".join(err.split())


def test_scene_dir_of_house_files(tmp_path):
    from plmd_cli.world import generate_house

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for seed in (1, 2):
        generate_house(seed).save(scenes / f"home{seed}.json")
    cfg = CollectConfig(scene_dir=str(scenes), steps=20, every=10, resolution=32, min_pixels=10)
    res = collect(cfg, tmp_path / "data")
    ds = open_dataset(tmp_path / "data")
    assert {r["scene"] for r in ds.records} == {"home1", "home2"}
    assert res["counts"]["scenes_train"] == 1 and res["counts"]["scenes_val"] == 1


def test_crop_like_pair_recrops_a_scene_map_exactly_as_each_pair_was(tmp_path):
    from plmd_cli.data.pairs import crop_like_pair
    from plmd_cli.labelmap import read_label_map

    out = tmp_path / "data"
    r = run_cli("collect", *TINY, "--scenes", "1", "--augment", "3", "--out", out)
    assert r.returncode == 0, r.stderr
    ds = open_dataset(out)
    rotated = [rec for rec in ds.records if rec["aug"] > 0 and rec["angle_deg"] % 90]
    assert rotated, "the test needs pairs seen at an arbitrary angle"
    for rec in ds.records:
        unit = rec["id"].split("_t")[0]
        truth = read_label_map(out / "episodes" / unit / "truth.png", ds.palette)
        again, = crop_like_pair(ds, rec, [truth])
        assert (again == ds.read(rec, "truth")).all(), rec["id"]


def test_collect_family_names_its_houses_and_refuses_a_scene_dir(cli, tmp_path):
    out = tmp_path / "data"
    r = cli("collect", "--scenes", "1", "--steps", "30", "--every", "10", "--resolution", "32", "--seed", "8000",
            "--family", "apartment", "--explorer", "paths2d", "--out", out)
    assert r.code == 0, r.err
    ds = open_dataset(out, verify=True)
    assert {rec["scene"] for rec in ds.records} == {"house-apartment-008000"}
    assert json.loads((out / "collect_config.json").read_text())["family"] == "apartment"
    r = cli("collect", "--scene-dir", tmp_path, "--family", "loft", "--out", tmp_path / "o")
    assert r.code == 1 and "--family" in r.err
    r = cli("collect", "--family", "huge", "--out", tmp_path / "o2")
    assert r.code == 1 and "unknown" in r.err
