"""`plmd navigate` end to end on a tiny house: records, run.json, resume after SIGKILL, shards,
refusals with one sentence."""

import gzip
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from plmd_cli.core.io import read_jsonl
from tests.conftest import run_cli

# a 9 m2 house (seed 5100, 20-26 m2 footprint) keeps every episode to about a second
FAST = ["--scene-dir", None, "--max-steps", "40", "--semantics", "gt", "--seed", "2"]
TIMING = ("wall_s", "plmd_s", "video")


@pytest.fixture(scope="module")
def house_dir(tmp_path_factory):
    from plmd_cli.world import generate_house

    root = tmp_path_factory.mktemp("scenes")
    generate_house(5100, min_area=20, max_area=26).save(root / "tiny.json")
    return root


@pytest.fixture(scope="module")
def episodes_file(house_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("eps") / "gen"
    r = run_cli("navigate", "--task", "on", "--num-episodes", "4", "--scene-dir", house_dir, "--out", out,
                "--episodes-only", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)["episodes_file"]


def _args(house_dir, *extra):
    return [str(house_dir) if a is None else a for a in FAST] + list(extra)


def _strip(records):
    return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in records), key=lambda r: int(r["episode_id"]))


@pytest.fixture(scope="module")
def reference(house_dir, episodes_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    r = run_cli("navigate", "--episodes", episodes_file, *_args(house_dir), "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_a_run_writes_records_and_provenance(reference, episodes_file):
    out, result = reference
    recs = read_jsonl(out / "episodes.jsonl")
    assert len(recs) == 4 and result["summary"]["episodes"] == 4
    for key in ("episode_id", "scene_id", "task", "success", "spl", "soft_spl", "distance_to_goal", "steps",
                "wall_s", "plmd_s", "plmd_calls"):
        assert key in recs[0]
    run = json.loads((out / "run.json").read_text())
    assert run["format"] == "plmd-navigation" and run["format_version"] == 1 and run["plmd"] is None
    assert run["episodes_file"] == episodes_file and len(run["episodes_sha256"]) == 64
    assert run["scene_set"].startswith("dir:") and run["num_episodes"] == 4 and run["command"][1] == "navigate"
    assert run["config"]["nav"]["max_steps"] == 40 and run["machine"]["node"] and run["machine"]["cpu_model"]


def test_sigkill_then_resume_gives_the_same_records(reference, house_dir, episodes_file, tmp_path):
    ref_out, _ = reference
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "plmd_cli", "navigate", "--episodes", episodes_file, *_args(house_dir), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records = out / "episodes.jsonl"
    deadline = time.time() + 90
    while time.time() < deadline and proc.poll() is None and not (records.exists() and records.read_bytes().count(b"\n") >= 1):
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(read_jsonl(records))
    assert 1 <= done < 4, "the run must be killed mid-way for this test to mean anything"
    with open(records, "ab") as f:
        f.write(b'{"episode_id": "3", "succ')  # and a torn line, as a kill mid-write leaves one
    r = run_cli("navigate", "--episodes", episodes_file, *_args(house_dir), "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["resumed"] == done
    assert _strip(read_jsonl(records)) == _strip(read_jsonl(ref_out / "episodes.jsonl"))


def test_shards_cover_every_episode_once(reference, house_dir, episodes_file, tmp_path):
    ref_out, _ = reference
    ids = []
    for i in range(2):
        r = run_cli("navigate", "--episodes", episodes_file, *_args(house_dir), "--out", tmp_path / "sh",
                    "--shard", f"{i}/2", "--json")
        assert r.returncode == 0, r.stderr
        ids += [rec["episode_id"] for rec in read_jsonl(tmp_path / "sh" / f"shard-{i}-of-2" / "episodes.jsonl")]
    assert sorted(ids) == ["0", "1", "2", "3"]
    merged = [rec for i in range(2) for rec in read_jsonl(tmp_path / "sh" / f"shard-{i}-of-2" / "episodes.jsonl")]
    assert _strip(merged) == _strip(read_jsonl(ref_out / "episodes.jsonl"))  # shards do not change an episode


def test_other_settings_in_the_same_folder_are_refused(reference, house_dir, episodes_file, cli):
    out, _ = reference
    code, _, err = cli("navigate", "--episodes", episodes_file, *_args(house_dir)[:-2], "--seed", "9", "--out", out)
    assert code == 1 and "other settings" in err and "seed: " in err and "9 here" in " ".join(err.split())


def test_a_run_is_extended_with_a_larger_episode_count(reference, house_dir, episodes_file, tmp_path, cli):
    out = tmp_path / "grow"
    first = cli("navigate", "--episodes", episodes_file, "--num-episodes", "2", *_args(house_dir), "--out", out, "--json")
    assert first.code == 0, first.err
    more = cli("navigate", "--episodes", episodes_file, "--num-episodes", "4", *_args(house_dir), "--out", out, "--json")
    assert more.code == 0, more.err
    result = json.loads(more.out)
    assert result["ran"] == 2 and result["resumed"] == 2 and result["summary"]["episodes"] == 4
    assert _strip(read_jsonl(out / "episodes.jsonl")) == _strip(read_jsonl(reference[0] / "episodes.jsonl"))


@pytest.mark.parametrize("args,needle", [
    (["--strategy", "teleport"], "--strategy 'teleport' is unknown"),
    (["--strategy", "iin"], "is for IIN, not ON"),
    (["--task", "pointnav"], "--task must be one of"),
    (["--no-clustering"], "add --plmd"),
    (["--plmd", "/nonexistent/ckpt"], "not a checkpoint folder"),
    (["--shard", "2/2"], "--shard"),
    (["--houses", "1-3"], "training houses"),
    (["--diffuse", "100", "--plmd"], "--diffuse must look like"),
    (["--plmd", "--diffuse-steps", "500"], "exceeds the checkpoint's T"),
])
def test_bad_arguments_exit_1_with_one_sentence(cli, tmp_path, args, needle):
    code, _, err = cli("navigate", "--num-episodes", "1", "--out", tmp_path / "o", *args)
    assert code == 1 and needle in err and "Traceback" not in err


def test_bad_episode_files_exit_1_with_one_sentence(cli, tmp_path):
    bad = tmp_path / "bad.json.gz"
    bad.write_bytes(gzip.compress(b'{"episodes": [{"episode_id": 1}]}'))
    for path, needle in ((bad, "episode #0 is malformed"), (tmp_path / "missing.json.gz", "does not exist")):
        code, _, err = cli("navigate", "--episodes", path, "--out", tmp_path / "o")
        assert code == 1 and needle in err and "Traceback" not in err
        assert len(err.strip().splitlines()) <= 3  # one sentence (rich may wrap it)


def test_list_says_what_each_strategy_is_and_is_not(cli):
    code, out, _ = cli("navigate", "--list", "--json")
    items = {s["name"]: s for s in json.loads(out)["strategies"]}
    assert code == 0 and set(items) == {"fbe", "prior", "mcoconav", "iin", "oracle-map"}
    assert all(s["summary"] and s["limits"] for s in items.values()) and items["mcoconav"]["tasks"] == ["mron"]


def test_two_workers_give_the_same_records(reference, house_dir, episodes_file, tmp_path):
    ref_out, _ = reference
    r = run_cli("navigate", "--episodes", episodes_file, *_args(house_dir), "--out", tmp_path / "w2", "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert _strip(read_jsonl(tmp_path / "w2" / "episodes.jsonl")) == _strip(read_jsonl(ref_out / "episodes.jsonl"))


def test_an_unservable_episode_is_skipped_recorded_and_counted(house_dir, episodes_file, tmp_path, cli):
    from plmd_cli.labelmap import load_palette
    from plmd_cli.world import load_scene

    doc = json.loads(gzip.open(episodes_file, "rt").read())
    present = {i.category for i in load_scene(str(house_dir / "tiny.json")).instances}
    missing = next(c for c in load_palette("plmd").categories if c not in present)
    doc["episodes"][1]["object_category"] = missing  # the house has none: no view point can serve it
    bad = tmp_path / "bad.json.gz"
    with gzip.open(bad, "wt") as f:
        json.dump(doc, f)
    out = tmp_path / "run"
    r = cli("navigate", "--episodes", bad, *_args(house_dir), "--out", out, "--json")
    assert r.code == 0, r.err
    result = json.loads(r.out)
    assert result["summary"]["skipped"] == 1 and result["summary"]["episodes"] == 3
    assert [s["episode_id"] for s in result["skipped"]] == [doc["episodes"][1]["episode_id"]]
    assert missing in result["skipped"][0]["reason"]
    assert len(read_jsonl(out / "skipped.jsonl")) == 1 and len(read_jsonl(out / "episodes.jsonl")) == 3
    assert [s["episode_id"] for s in json.loads((out / "run.json").read_text())["skipped"]] == ["1"]
    again = cli("navigate", "--episodes", bad, *_args(house_dir), "--out", out, "--json")  # resumes: nothing to run
    assert json.loads(again.out)["ran"] == 0
    refused = cli("navigate", "--episodes", bad, *_args(house_dir), "--out", tmp_path / "strict", "--refuse-unservable")
    assert refused.code == 1 and missing in refused.err and "Traceback" not in refused.err
