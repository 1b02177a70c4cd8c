"""scripts/own_maps.sh, the "train on your own maps" recipe (docs/own-maps.md), end to end at toy
size: four small procedural houses exported as SemExp (semexp16) top-down maps stand in for a
user's maps, a 16 px tiny checkpoint stands in for the shipped one (CKPT), and every stage runs
for a few steps: collect (FBE), fine-tune, from scratch, the three evaluations, navigation with the
fine-tune, without PLMD and oracle-map, the report tables. Each stage's records are checked."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "own_maps.sh"
SEEDS = range(5100, 5104)
VAL = "house-005103"


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _tiny_checkpoint(root: Path) -> Path:
    """A 16 px categorical tiny PLMD trained for 2 steps on synthetic pairs (the palette the maps use)."""
    import torch

    from plmd_cli.data.synthetic import SyntheticConfig, write_dataset
    from plmd_cli.diffusion.train import TrainConfig, train

    torch.set_num_threads(1)
    data = write_dataset(root / "synthetic", scenes=4, pairs_per_scene=2, cfg=SyntheticConfig(resolution=16), seed=3)
    out = root / "tiny-ckpt"
    train(TrainConfig.from_flat(data=str(data), out=str(out), arch="tiny", head="categorical", T=10, default_steps=4,
                                steps=2, batch_size=2, ckpt_every=10**6, val_every=10**6, val_steps=2, precision="fp32"))
    return out


@pytest.mark.slow
def test_the_own_maps_recipe_runs_every_stage(tmp_path, cli):
    houses, maps = tmp_path / "houses", tmp_path / "maps"
    assert cli("scenes", "generate", "--out", houses, "--count", len(SEEDS), "--seed", SEEDS[0],
               "--min-area", 20, "--max-area", 30).code == 0
    for seed in SEEDS:
        name = f"house-{seed:06d}"
        assert cli("scenes", "export", houses / f"{name}.json", "--layout", "semexp16",
                   "--out", maps / f"{name}.npy").code == 0
    split = tmp_path / "val_scenes.txt"
    split.write_text(f"# held out\n{VAL}\n")
    ckpt = _tiny_checkpoint(tmp_path)

    out = tmp_path / "own"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "OMP_NUM_THREADS": "1", "CKPT": str(ckpt), "SPLIT_FILE": str(split), "COLLECT_STEPS": "60",
           "EVERY": "20", "MIN_PIXELS": "10", "STEPS": "2", "BATCH": "2", "FROM_SCRATCH": "1", "EPISODES": "1",
           "MAX_STEPS": "60", "WORKERS": "1", "TRAIN_ARGS": "--val-pairs 2 --precision fp32",
           "REPORT_FORMAT": "markdown", "COLUMNS": "200"}
    start = time.perf_counter()
    run = subprocess.run(["bash", str(SCRIPT), str(maps), str(out)], capture_output=True, text=True, env=env,
                         timeout=300)
    seconds = time.perf_counter() - start
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    log = run.stdout

    # Every step: a banner and its time.
    assert [line.split("]")[0] for line in log.splitlines() if line.startswith("==> [")] == \
        [f"==> [{i}/8" for i in range(1, 9)]
    assert [line.split("]")[0] for line in log.splitlines() if line.startswith("<== [") and " done in " in line] == \
        [f"<== [{i}/8" for i in range(1, 9)]
    assert "own_maps.sh: all steps done in" in log, log[-2000:]

    # 1. The dataset: pairs from every map, the split file's map held out.
    data = out / "data"
    meta = json.loads((data / "dataset.json").read_text())
    assert meta["resolution"] == 16  # the checkpoint's
    assert meta["scenes"] == {f"house-{s:06d}": ("val" if s == SEEDS[-1] else "train") for s in SEEDS}
    manifest = _lines(data / "manifest.jsonl")
    assert {p["split"] for p in manifest} == {"train", "val"}
    shards = sorted(data.glob("episodes/*/pairs.jsonl"))
    assert len(shards) == len(SEEDS) and sum(len(_lines(s)) for s in shards) == len(manifest)
    val_ids = [p["id"] for p in manifest if p["split"] == "val"]
    assert val_ids and all(p["scene"] == VAL for p in manifest if p["split"] == "val")

    # 2. The checkpoints: the fine-tune starts from CKPT's weights, the scratch run from none; both
    #    build CKPT's networks and sample at its default steps.
    source = json.loads((ckpt / "config.json").read_text())["model"]
    ft = json.loads((out / "ckpt-ft" / "config.json").read_text())
    scratch = json.loads((out / "ckpt-scratch" / "config.json").read_text())
    assert ft["training"]["init_from"]["checkpoint"] == str(ckpt)
    assert "init_from" not in scratch["training"]
    for name, cfg in (("ckpt-ft", ft), ("ckpt-scratch", scratch)):
        assert cfg["model"] == source and (out / name / "model.safetensors").is_file(), name
        assert {k: v["steps_done"] for k, v in cfg["training"]["stages"].items()} == {"obstacle": 2, "semantic": 2}

    # 3. The evaluations: the same val pairs, CKPT with the baselines, the two new models' PLMD rows.
    evals = {n: json.loads((out / f"eval-{n}" / "evaluation.json").read_text()) for n in ("shipped", "ft", "scratch")}
    for name, ev in evals.items():
        assert ev["pairs"] == val_ids and ev["config"]["split"] == "val"
        assert {"plmd", "plmd_mode"} <= set(ev["aggregate"]), name
        assert ev["aggregate"]["plmd"]["pairs"] == len(val_ids)
    assert evals["shipped"]["config"]["checkpoint"] == str(ckpt)
    assert {"free", "unknown", "nn_top1", "chance"} <= set(evals["shipped"]["variants"])
    assert evals["ft"]["variants"] == evals["scratch"]["variants"] == ["plmd", "plmd_mode"]

    # 4. Navigation: one episode file, on the held-out map only, run alone, with the fine-tune, and by oracle-map.
    assert sorted(p.name for p in (out / "maps-val").iterdir()) == [f"{VAL}.npy"]
    with gzip.open(out / "nav-episodes" / "episodes.json.gz", "rt") as f:
        episodes = json.load(f)["episodes"]
    assert len(episodes) == 1
    runs = {n: _lines(out / n / "episodes.jsonl") for n in ("nav-fbe", "nav-fbe-plmd-ft", "nav-oracle-map")}
    for name, records in runs.items():
        assert [r["episode_id"] for r in records] == [episodes[0]["episode_id"]], name
        assert {"success", "spl", "steps"} <= set(records[0])
    assert runs["nav-fbe-plmd-ft"][0]["plmd"] is True and runs["nav-fbe"][0]["plmd"] is False
    command = json.loads((out / "nav-fbe-plmd-ft" / "run.json").read_text())["command"]
    assert command[command.index("--plmd") + 1] == str(out / "ckpt-ft")

    # 5. The report: the quality table, every model side by side, the paired gain table.
    assert "Map quality against the baselines" in log and "| PLMD, posterior mode |" in log
    comparison = [line for line in log.splitlines() if "posterior mode" in line and line.startswith("| ") and "(1 houses)" in line]
    labels = {line.split(" | ")[1] for line in comparison}
    assert labels == {"PLMD tiny-ckpt (reference), posterior mode", "PLMD ckpt-ft, posterior mode", "PLMD ckpt-scratch, posterior mode"}
    assert all(f"| {len(val_ids)} |" in line for line in comparison)
    assert "What the plug-in buys" in log and "(first step, frontier" in log and "GT label maps" in log
    print(f"own_maps.sh at toy size: {seconds:.1f} s")
