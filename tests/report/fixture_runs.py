"""A small, deterministic runs folder for `plmd report` tests: navigation runs, evaluations (format 1
and 2), benchmarks, checkpoint folders and a corrupt and a foreign record.

Episodes are drawn from a generator seeded by the run's name, rounded to 4 decimals, so every file
(and every golden rendering made from them) is the same on every machine.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path

import numpy as np

SHA_DEFAULT = "a" * 64
SHA_OLD = "b" * 64  # another default-variant checkpoint: a mixed-provenance warning in `main`
SHA_IRSDE = "c" * 64
SHA_CNN_RUN = "d" * 64  # what the cnn run used; its folder now holds SHA_CNN_NOW (marked)
SHA_CNN_NOW = "e" * 64
EPISODES_SHA = {"on": "1" * 64, "iin": "2" * 64, "mron": "3" * 64}

TRAINING = {
    "dataset": "data/h60",
    "dataset_pairs": {"train": 1824, "val": 456},
    "stages": {"obstacle": {"done": True, "steps_done": 7000, "seconds": 2759.0},
               "semantic": {"done": True, "steps_done": 4500, "seconds": 1951.8}},
    "train_config": {"arch": "small", "batch_size": 8, "lr": 0.0005, "supervision": "truth", "loss": "l2",
                     "loss_weight": "x0", "prediction": "x0", "seed": 0, "augment": True},
}


def _write(path: Path, doc) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")


def write_checkpoint(folder: Path, variant="plmd", fusion="spade", T=100, sha=SHA_DEFAULT, training=TRAINING,
                     default_steps: int = 0) -> None:
    """Only config.json: reports read that (torch-free), never the weights."""
    _write(folder / "config.json", {
        "format": "plmd-checkpoint", "format_version": 1, "plmd_version": "0.1.0", "variant": variant,
        "model": {"variant": variant, "fusion": fusion, "T": T, "arch": "small", "resolution": 128,
                  "schedule": "cosine", "eps": 0.005, "max_sigma": 0.1176, "prediction": "x0",
                  **({"default_steps": default_steps} if default_steps else {})},
        "resolution": 128, "palette": "plmd", "training": training, "files": {"model.safetensors": sha}})


def episodes(name: str, n: int, p: float, plmd_share: float | None, first_id: int = 0) -> list[dict]:
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    out = []
    for i in range(n):
        success = int(rng.random() < p)
        steps = int(rng.integers(60, 500))
        wall = round(steps * 0.04 * (1 + (plmd_share or 0.0)), 4)
        out.append({"episode_id": f"ep{first_id + i:03d}", "scene_id": f"house-{1000 + i % 5}", "success": success,
                    "spl": round(success * float(rng.uniform(0.2, 0.9)), 4), "soft_spl": round(float(rng.uniform(0.1, 0.9)), 4),
                    "distance_to_goal": round(float(rng.uniform(0, 6)) * (1 - success), 4), "steps": steps, "wall_s": wall,
                    "plmd_s": round(wall * plmd_share, 4) if plmd_share else 0.0,
                    "plmd_calls": (max(0, (steps - 100) // 50 + 1) if plmd_share else 0)})
    return out


def write_nav(runs: Path, name: str, task: str, strategy: str, *, p: float = 0.5, n: int = 10, num: int | None = None,
              plmd: dict | None = None, scene_set: str = "heldout-houses", episodes_sha: str | None = None,
              machine: str | dict = "box-a", shard: tuple[int, int] | None = None, first_id: int = 0,
              max_steps: int = 500) -> Path:
    folder = runs / name
    block = None
    if plmd is not None:
        block = {"checkpoint": "ckpt/plmd", "checkpoint_sha256": SHA_DEFAULT, "diffuse": [100, 50], "steps": None,
                 "clustering": True, "image_replacement": False, "weights": [0.5, 0.4, 0.1], **plmd}
    _write(folder / "run.json", {
        "format": "plmd-navigation", "format_version": 1, "task": task, "strategy": strategy, "plmd": block,
        "episodes_file": f"episodes/{task}.json.gz", "episodes_sha256": episodes_sha or EPISODES_SHA[task],
        "scene_set": scene_set, "num_episodes": num or n, "seed": 0, "shard": list(shard) if shard else None,
        # navigate --out OUT --shard i/n writes OUT/shard-i-of-n and records the command it was given
        "command": ["/venv/bin/plmd", "navigate", "--task", task, "--strategy", strategy,
                    "--out", f"runs/{name.rsplit('/shard-', 1)[0]}"]
        + (["--shard", f"{shard[0]}/{shard[1]}"] if shard else []),
        "config": {"nav": {"task": task, "strategy": strategy, "max_steps": max_steps, "success_distance_m": 0.1,
                           "prior": {"every": 25}}},
        "plmd_version": "0.1.0", "machine": machine if isinstance(machine, dict) else {"node": machine}, "device": "cpu"})
    eps = episodes(name, n, p, 0.18 if plmd is not None else None, first_id)
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e, sort_keys=True) + "\n" for e in eps))
    return folder


def _agg(psnr, full, iou, miou, bf1, hit, pairs=40, trials=30, extra=None) -> dict:
    d = {"pairs": pairs, "psnr": psnr, "psnr_full": full, "obstacle_iou": iou, "semantic_miou": miou,
         "boundary_f1": bf1, "goal_hit_rate": hit, "goal_trials": trials, "seconds_per_pair": 0.5}
    for k in ("psnr", "psnr_full", "obstacle_iou", "semantic_miou", "boundary_f1"):
        d[f"{k}_n"] = pairs
    return {**d, **(extra or {})}


def write_evaluations(runs: Path) -> None:
    # Format 2: provenance with the checkpoint's identity, accuracy, probability goal hits, chance.
    v2 = {"unknown": _agg(6.33, 11.45, 0.0, 0.0, 0.54, 0.0, extra={"accuracy": 0.45, "goal_hit_rate_prob": 0.0}),
          "free": _agg(9.57, 12.69, 0.0, 0.0, 0.48, 0.0, extra={"accuracy": 0.62, "goal_hit_rate_prob": 0.0}),
          "nn_top1": _agg(7.81, 10.84, 0.10, 0.003, 0.71, 0.0567, extra={"accuracy": 0.5}),
          "nn_top5_oracle": _agg(7.91, 10.78, 0.10, 0.002, 0.71, 0.0513, extra={"accuracy": 0.51}),
          "chance": {"pairs": 40, "goal_hit_rate": 0.0867, "goal_trials": 30},
          "plmd": _agg(8.22, 11.86, 0.28, 0.010, 0.69, 0.0233, extra={"accuracy": 0.55, "goal_hit_rate_prob": 0.2,
                                                                       "goal_trials_prob": 30}),
          "plmd_mode": _agg(9.9, 12.9, 0.31, 0.006, 0.66, 0.0333, extra={"accuracy": 0.66, "goal_hit_rate_prob": 0.2,
                                                                        "goal_trials_prob": 30})}
    _write(runs / "eval-plmd" / "evaluation.json", {
        "format": "plmd-evaluation", "format_version": 2, "config": {"data": "data/h60", "split": "val", "steps": 25},
        "variants": list(v2), "dataset": {"root": "data/h60", "split": "val", "pairs": 40}, "aggregate": v2, "records": [],
        "provenance": {"command": ["plmd", "evaluate"], "plmd_version": "0.1.0", "machine": {"node": "box-a"},
                       "device": "cpu", "scene_set": "h60:val",
                       "models": {"plmd": {"checkpoint": "ckpt/plmd", "checkpoint_sha256": SHA_DEFAULT,
                                           "model": {"variant": "plmd", "fusion": "spade", "T": 100}}}}})
    # Format 1 (today's writer): no provenance, the checkpoint path and its weights hash only.
    _write(runs / "eval-ir-sde" / "evaluation.json", {
        "format": "plmd-evaluation", "format_version": 1,
        "config": {"data": "data/h60", "split": "val", "checkpoint": "runs/ckpt-ir-sde", "steps": None},
        "checkpoint_files": {"model.safetensors": SHA_IRSDE}, "variants": ["plmd", "free"],
        "dataset": {"root": "data/h60", "split": "val", "pairs": 40},
        "aggregate": {"plmd": _agg(7.5, 10.9, 0.2, 0.004, 0.6, 0.01), "free": _agg(9.57, 12.69, 0.0, 0.0, 0.48, 0.0)},
        "records": []})


def write_benchmarks(runs: Path) -> None:
    _write(runs / "bench-complete" / "benchmark.json", {
        "machine": {"cpu": "x86_64", "cores": 2},
        "results": [
            {"arch": "small", "variant": "plmd", "resolution": 128, "device": "cpu", "threads": 2,
             "parameters": {"main": 179955, "guide": 167603}, "gmacs_per_step": 1.09, "gflops_per_step": 2.18,
             "gflops_per_completion": {"100": 218.0, "50": 109.0, "25": 54.5},
             "latency_per_completion": {"100": {"median_s": 2.22, "min_s": 2.1}, "25": {"median_s": 0.6, "min_s": 0.58}}},
            {"arch": "paper", "variant": "plmd", "resolution": 256, "device": "cpu", "threads": 2,
             "parameters": {"main": 2000000, "guide": 1900000}, "gmacs_per_step": 32.0, "gflops_per_step": 64.0,
             "gflops_per_completion": {"100": 6400.0}}]})
    _write(runs / "bench-navigate" / "benchmark.json", {
        "format": "plmd-benchmark", "format_version": 1, "benchmark": "navigate", "machine": {"node": "box-a"},
        "results": [{"task": "on", "strategy": "prior", "plmd": False, "episodes": 20, "episodes_per_min": 6.0},
                    {"task": "on", "strategy": "prior", "plmd": True, "episodes": 20, "episodes_per_min": 5.2,
                     "plmd_share": 0.131}]})


def build_runs(root: Path) -> Path:
    """root/ckpt/plmd (the default checkpoint) and root/runs/...; returns root/runs."""
    root = Path(root)
    write_checkpoint(root / "ckpt" / "plmd")
    runs = root / "runs"
    one_net = {**TRAINING, "stages": {"semantic": {"done": True, "steps_done": 11500, "seconds": 4700.0}}}
    write_checkpoint(runs / "ckpt-ir-sde", variant="ir-sde", sha=SHA_IRSDE, training=one_net)
    write_checkpoint(runs / "ckpt-fusion-cnn", fusion="cnn", sha=SHA_CNN_NOW)
    default = {}
    # Table 1
    write_nav(runs, "nav-on-fbe", "on", "fbe", p=0.4)
    write_nav(runs, "nav-on-fbe-plmd", "on", "fbe", p=0.5, plmd={
        "checkpoint": "ckpt/plmd-old", "checkpoint_sha256": SHA_OLD, "model": {"variant": "plmd", "fusion": "spade", "T": 100}})
    write_nav(runs, "nav-on-prior", "on", "prior", p=0.5)
    write_nav(runs, "nav-on-prior-plmd", "on", "prior", p=0.6, plmd=default)
    write_nav(runs, "nav-iin-iin", "iin", "iin", p=0.6)
    write_nav(runs, "nav-iin-iin-plmd", "iin", "iin", p=0.7, plmd=default)
    write_nav(runs, "nav-mron-mcoconav-plmd", "mron", "mcoconav", p=0.7, plmd=default)
    write_nav(runs, "nav-on-oracle-map", "on", "oracle-map", p=0.9)
    # Tables 2 and 3
    write_nav(runs, "nav-mron-mcoconav-plmd-ir-sde", "mron", "mcoconav", p=0.6,
              plmd={"checkpoint": "runs/ckpt-ir-sde", "checkpoint_sha256": SHA_IRSDE})
    write_nav(runs, "nav-on-prior-plmd-nocluster", "on", "prior", p=0.55, plmd={"clustering": False})
    write_nav(runs, "nav-mron-mcoconav-plmd-imgrep", "mron", "mcoconav", p=0.65, n=6, num=10,
              plmd={"image_replacement": True})
    # Figure 5 and cluster weights
    write_nav(runs, "nav-on-prior-plmd-d50-50", "on", "prior", p=0.45, plmd={"diffuse": [50, 50]})
    write_nav(runs, "nav-on-prior-plmd-d200-100", "on", "prior", p=0.5, plmd={"diffuse": [200, 100]})
    write_nav(runs, "nav-mron-mcoconav-plmd-w70-20-10", "mron", "mcoconav", p=0.6, plmd={"weights": [0.7, 0.2, 0.1]})
    # Steps T and fusion
    write_nav(runs, "nav-iin-iin-plmd-T50", "iin", "iin", p=0.6, plmd={
        "checkpoint": "runs/ckpt-T50", "checkpoint_sha256": "f" * 64, "model": {"variant": "plmd", "fusion": "spade", "T": 50}})
    write_nav(runs, "nav-iin-iin-plmd-s25", "iin", "iin", p=0.55, plmd={"steps": 25})
    write_nav(runs, "nav-iin-iin-plmd-fusion-cnn", "iin", "iin", p=0.6, plmd={
        "checkpoint": "runs/ckpt-fusion-cnn", "checkpoint_sha256": SHA_CNN_RUN,
        "model": {"variant": "plmd", "fusion": "cnn", "T": 100}})
    write_evaluations(runs)
    write_benchmarks(runs)
    # A record that does not parse and one from another tool: both skipped with a warning.
    (runs / "broken").mkdir()
    (runs / "broken" / "run.json").write_text('{"format": "plmd-navigation", "task": ')
    _write(runs / "foreign" / "evaluation.json", {"format": "someone-elses-eval", "aggregate": {}})
    return runs
