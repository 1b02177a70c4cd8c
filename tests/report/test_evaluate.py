"""`plmd evaluate` on tiny hand-built datasets: baselines, retrieval, resume, bad inputs."""

import json
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.store import open_dataset
from plmd_cli.labelmap import FREE, UNKNOWN
from plmd_cli.report.evaluate import (
    EvaluateConfig,
    RetrievalIndex,
    evaluate,
    evaluate_pair,
)
from tests.report.toydata import write_toy_dataset


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return write_toy_dataset(tmp_path_factory.mktemp("toy") / "data")




def test_baselines_end_to_end(toy, tmp_path, cli):
    out = tmp_path / "run"
    code, stdout, _ = cli("evaluate", "--data", toy, "--out", out, "--json")
    assert code == 0
    summary = json.loads(stdout)
    doc = json.loads((out / "evaluation.json").read_text())
    agg = doc["aggregate"]
    assert set(agg) == {"unknown", "free", "nn_top1", "nn_top5_oracle", "chance"} == set(summary["aggregate"])
    assert doc["dataset"]["references"] == {"truth": 4, "target": 0}
    assert len(doc["records"]) == 4 and all(r["reference"] == "truth" for r in doc["records"])
    # Leaving unknown cells unknown finds no obstacle and no hidden goal.
    assert agg["unknown"]["obstacle_iou"] == 0.0
    assert agg["unknown"]["goal_hit_rate"] == 0.0 and agg["unknown"]["goal_trials"] > 0
    # Toy houses are mostly free space, so filling with free beats leaving unknown.
    assert agg["free"]["psnr"] > agg["unknown"]["psnr"]
    # The oracle picks the best of 5 by unknown-region PSNR, so it is never worse than top-1.
    assert agg["nn_top5_oracle"]["psnr"] >= agg["nn_top1"]["psnr"] - 1e-9
    assert doc["timing"]["pairs_per_s"] > 0
    # Chance: a random cell of a toy house lands within 1 m of its bed or chairs sometimes, not always.
    assert 0 < agg["chance"]["goal_hit_rate"] < 1 and agg["chance"]["goal_trials"] == agg["free"]["goal_trials"]
    assert agg["chance"]["psnr"] is None
    assert 0 <= agg["free"]["accuracy"] <= 1 and agg["unknown"]["accuracy"] == 0.0
    assert doc["format_version"] == 2 and doc["provenance"]["plmd_version"] and doc["provenance"]["scene_set"]
    # Per goal category: the trials add up and their rates average back to the overall rate.
    per = agg["chance"]["goal_hits_by_category"]
    assert sum(g["trials"] for g in per.values()) == agg["chance"]["goal_trials"]
    mean = sum(g["trials"] * g["goal_hit_rate"] for g in per.values()) / agg["chance"]["goal_trials"]
    assert abs(mean - agg["chance"]["goal_hit_rate"]) < 1e-9
    code, _, shown = cli("evaluate", "--data", toy, "--out", out)  # resumed: every pair is scored
    assert code == 0 and "goal hit rate per hidden goal category" in shown
    assert all(f"{g} ({v['trials']})" in shown for g, v in per.items())
    grid = np.asarray(Image.open(out / "grid.png"))
    assert grid.shape[0] > 4 * 100 and grid.shape[2] == 3


def test_resume_skips_done_pairs_and_rejects_a_changed_config(toy, tmp_path):
    cfg = EvaluateConfig(data=str(toy), variants=("free", "unknown"), limit=3)
    first = evaluate(cfg, tmp_path / "run")
    again = evaluate(cfg, tmp_path / "run")
    assert again["timing"]["pairs_computed"] == 0
    assert again["aggregate"] == first["aggregate"]
    from plmd_cli.core.errors import PlmdError

    with pytest.raises(PlmdError, match="different configuration") as refused:
        evaluate(EvaluateConfig(data=str(toy), variants=("free",), limit=3), tmp_path / "run")
    assert "variants: ['free', 'unknown'] there, ['free'] here" in str(refused.value)
    # A folder written before a setting existed names it, so an upgraded user sees why it is refused.
    written = json.loads((tmp_path / "run" / "config.json").read_text())
    del written["config"]["noise"], written["config"]["retrieval_data"]
    (tmp_path / "run" / "config.json").write_text(json.dumps(written))
    with pytest.raises(PlmdError, match="noise: 'shared' there, 'per-pair' here\\)"):
        evaluate(cfg, tmp_path / "run")  # a folder from before --noise drew one noise for all pairs
    # ... and resumes when asked for what it did; a missing retrieval_data is the old behaviour (None).
    again = evaluate(replace(cfg, noise="shared"), tmp_path / "run")
    assert again["timing"]["pairs_computed"] == 0 and again["aggregate"] == first["aggregate"]


def test_scores_against_the_target_without_truth(tmp_path):
    data = write_toy_dataset(tmp_path / "data", scenes_train=1, scenes_val=1, with_truth=False)
    doc = evaluate(EvaluateConfig(data=str(data), variants=("free",)), tmp_path / "run")
    assert doc["dataset"]["references"] == {"truth": 0, "target": 2}
    # The target never saw its last 4 columns, so they are outside the scored region.
    rec = doc["records"][0]
    assert rec["region_cells"] <= 32 * 28


def test_reference_target_scores_against_the_explored_map_even_when_truth_exists(toy, tmp_path):
    by_truth = evaluate(EvaluateConfig(data=str(toy), variants=("free",)), tmp_path / "truth")
    by_target = evaluate(EvaluateConfig(data=str(toy), variants=("free",), reference="target"), tmp_path / "target")
    assert by_truth["dataset"]["references"]["truth"] > 0
    assert by_target["dataset"]["references"] == {"truth": 0, "target": len(by_target["records"])}
    # The toy targets miss their last columns, so fewer cells are scored against them.
    assert sum(r["region_cells"] for r in by_target["records"]) < sum(r["region_cells"] for r in by_truth["records"])


def test_retrieval_finds_an_exact_match_on_the_observed_cells():
    rng = np.random.default_rng(0)
    targets = rng.integers(1, 5, size=(6, 16, 16)).astype(np.int16)
    query = targets[4].copy()
    query[:, 8:] = UNKNOWN
    index = RetrievalIndex(targets, [f"t{i}" for i in range(6)])
    assert index.nearest(query, 3)[0] == 4


class OracleCompleter:
    """Stands in for the model: returns the scene's true layout (the best possible completion)."""

    def __init__(self, truth):
        self.truth = truth

    def complete_all(self, maps, steps=None, sampler="sde", seed=0, samples=1):
        from plmd_cli.diffusion.complete import Completion
        from plmd_cli.labelmap import CATEGORY_BASE

        n = int(self.truth.max()) - CATEGORY_BASE + 1
        probs = np.stack([(self.truth == CATEGORY_BASE + k).astype(np.float32) for k in range(n)])
        return [Completion(self.truth.copy(), probs, self.truth.copy()) for _ in maps]


def test_model_predictions_are_scored_like_the_baselines(toy):
    ds = open_dataset(toy)
    pair = ds.split("val")[0]
    truth = ds.read(pair, "truth")
    cfg = EvaluateConfig(data=str(toy), checkpoint="unused", variants=("plmd", "free"))
    rec = evaluate_pair(pair, ds, cfg.resolved_variants(), cfg, 0.1, None, {"plmd": OracleCompleter(truth)}, None)
    plmd = rec["variants"]["plmd"]
    assert plmd["identical_region"] and plmd["psnr"] == 100.0 and plmd["obstacle_iou"] == 1.0
    assert plmd["boundary_f1"] == 1.0
    assert all(plmd["goal_hits"].values()) and plmd["goal_hits"]
    assert plmd["goal_hits_prob"] == plmd["goal_hits"] and plmd["accuracy"] == 1.0
    assert rec["variants"]["free"]["psnr"] < 100.0


def test_each_pair_draws_its_own_noise_unless_shared(toy):
    """One noise draw for every pair made a single sample render the same layout on every map of
    the records before 2026-12-21; per-pair seeds come from (seed, pair id), so reruns agree."""
    ds = open_dataset(toy)
    pairs = ds.split("val")
    seeds: list[int] = []

    class SeedRecorder(OracleCompleter):
        def complete_all(self, maps, steps=None, sampler="sde", seed=0, samples=1):
            seeds.append(seed)
            return super().complete_all(maps, steps, sampler, seed, samples)

    def seeds_of(**kw):
        cfg = EvaluateConfig(data=str(toy), checkpoint="unused", variants=("plmd",), **kw)
        for pair in pairs:
            evaluate_pair(pair, ds, cfg.resolved_variants(), cfg, 0.1, None,
                          {"plmd": SeedRecorder(ds.read(pair, "truth"))}, None)
        out = list(seeds)
        seeds.clear()
        return out

    per_pair = seeds_of()
    assert len(set(per_pair)) == len(pairs) > 1
    assert seeds_of() == per_pair and seeds_of(seed=1) != per_pair
    assert seeds_of(noise="shared", seed=3) == [3] * len(pairs)
    with pytest.raises(PlmdError, match="--noise must be one of"):
        EvaluateConfig(data=str(toy), noise="fresh")


def test_toy_input_is_a_masked_target(toy):
    ds = open_dataset(toy)
    pair = ds.split("val")[0]
    inp, target = ds.read(pair, "input"), ds.read(pair, "target")
    obs = inp != UNKNOWN
    assert obs.any() and (inp[obs] == target[obs]).all()
    assert (target == FREE).mean() > 0.5


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--variants", "bogus"], "unknown --variants"),
        (["--variants", "plmd"], "--checkpoint"),
        (["--split", "test"], "no 'test' pairs"),
        (["--checkpoint", "/nonexistent/ckpt"], "does not exist"),
    ],
)
def test_bad_arguments_exit_1(toy, tmp_path, cli, args, needle):
    code, _, err = cli("evaluate", "--data", toy, "--out", tmp_path / "r", *args)
    assert code == 1 and needle in err


def test_bad_datasets_exit_1(tmp_path, cli):
    code, _, err = cli("evaluate", "--data", tmp_path / "missing")
    assert code == 1 and "does not exist" in err
    (tmp_path / "empty").mkdir()
    code, _, err = cli("evaluate", "--data", tmp_path / "empty")
    assert code == 1 and "dataset.json" in err
    data = write_toy_dataset(tmp_path / "data", scenes_train=1, scenes_val=1)
    with open(data / "manifest.jsonl", "a") as f:
        f.write(json.dumps({"id": "x", "split": "val"}) + "\n")
    code, _, err = cli("evaluate", "--data", data, "--out", tmp_path / "r")
    assert code == 1 and "does not match" in err


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny model: real loading and sampling, meaningless completions."""
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    from plmd_cli.diffusion.checkpoint import save_checkpoint
    from plmd_cli.diffusion.model import ModelConfig, PlmdModel
    from plmd_cli.labelmap import load_palette

    model = PlmdModel(ModelConfig(arch="tiny", resolution=32, T=4), load_palette("plmd"))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny", model, {"steps": 0})


def test_model_variant_runs_through_the_real_completer(toy, tiny_checkpoint, tmp_path, cli):
    out = tmp_path / "run"
    code, stdout, _ = cli("evaluate", "--data", toy, "--checkpoint", tiny_checkpoint, "--out", out,
                          "--variants", "plmd,free", "--steps", "2", "--json")
    assert code == 0
    doc = json.loads((out / "evaluation.json").read_text())
    assert set(doc["aggregate"]) == {"plmd", "free"} and doc["aggregate"]["plmd"]["pairs"] == 4
    for rec in doc["records"]:
        assert rec["variants"]["plmd"]["psnr"] is not None
    # Observations stay anchored: the model's prediction equals the input on observed cells.
    from plmd_cli.labelmap import read_label_map

    ds = open_dataset(toy)
    pid = doc["records"][0]["id"]
    pred = read_label_map(out / "examples" / f"{pid}_plmd.png", ds.palette)
    inp = ds.read(next(p for p in ds.records if p["id"] == pid), "input")
    assert (pred[inp != UNKNOWN] == inp[inp != UNKNOWN]).all()


def test_checkpoint_with_another_palette_is_rejected(tiny_checkpoint, tmp_path, cli):
    data = write_toy_dataset(tmp_path / "data", scenes_train=1, scenes_val=1, palette="semexp")
    code, _, err = cli("evaluate", "--data", data, "--checkpoint", tiny_checkpoint, "--out", tmp_path / "r")
    assert code == 1 and "palette" in err


@pytest.fixture(scope="module")
def tiny_categorical_checkpoint(tmp_path_factory):
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    from plmd_cli.diffusion.checkpoint import save_checkpoint
    from plmd_cli.diffusion.model import ModelConfig, PlmdModel
    from plmd_cli.labelmap import load_palette

    model = PlmdModel(ModelConfig(arch="tiny", resolution=32, T=4, head="categorical"), load_palette("plmd"))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny-cat", model, {"steps": 0})


def test_posterior_mode_is_scored_beside_the_sample(toy, tiny_categorical_checkpoint, tmp_path, cli):
    out = tmp_path / "run"
    code, _, _ = cli("evaluate", "--data", toy, "--checkpoint", tiny_categorical_checkpoint, "--out", out,
                     "--steps", "3", "--variants", "plmd,plmd_mode,free")
    assert code == 0
    doc = json.loads((out / "evaluation.json").read_text())
    assert set(doc["aggregate"]) == {"plmd", "plmd_mode", "free"}
    assert doc["aggregate"]["plmd_mode"]["pairs"] == 4
    ds = open_dataset(toy)
    for rec in doc["records"]:
        assert "goal_hits_prob" in rec["variants"]["plmd_mode"]  # it has probabilities, as plmd does
    from plmd_cli.labelmap import read_label_map

    pid = doc["records"][0]["id"]
    inp = ds.read(next(p for p in ds.records if p["id"] == pid), "input")
    mode = read_label_map(out / "examples" / f"{pid}_plmd_mode.png", ds.palette)
    assert (mode[inp != UNKNOWN] == inp[inp != UNKNOWN]).all()


def test_an_obstacle_threshold_decides_the_mode_and_keeps_the_sample(toy, tiny_categorical_checkpoint, tmp_path):
    base = EvaluateConfig(data=str(toy), checkpoint=str(tiny_categorical_checkpoint), variants=("plmd", "plmd_mode"),
                          steps=3, limit=2, examples=0)
    argmax = evaluate(base, tmp_path / "argmax")
    high = evaluate(replace(base, obstacle_threshold=0.99), tmp_path / "high")
    for a, b in zip(argmax["records"], high["records"]):
        assert a["variants"]["plmd"]["psnr"] == b["variants"]["plmd"]["psnr"]  # the sample does not change
    # An untrained net's belief is mostly blocking labels (16 of 18): at 0.99 the mode calls none of them.
    assert high["aggregate"]["plmd_mode"]["obstacle_iou"] < argmax["aggregate"]["plmd_mode"]["obstacle_iou"]
    with pytest.raises(PlmdError, match="obstacle-threshold"):
        EvaluateConfig(data=str(toy), obstacle_threshold=1.5)


def test_posterior_mode_needs_a_categorical_head(toy, tiny_checkpoint, tmp_path, cli):
    code, _, err = cli("evaluate", "--data", toy, "--checkpoint", tiny_checkpoint, "--out", tmp_path / "a",
                       "--variants", "plmd_mode")
    assert code == 1 and "categorical" in err
    code, _, _ = cli("evaluate", "--data", toy, "--checkpoint", tiny_checkpoint, "--out", tmp_path / "b",
                     "--steps", "2", "--limit", "1")  # default variants: the mode is left out, not an error
    assert code == 0
    assert "plmd_mode" not in json.loads((tmp_path / "b" / "evaluation.json").read_text())["aggregate"]


def test_nn_baselines_retrieve_from_another_dataset_and_never_from_the_pairs_scored(toy, tmp_path, cli):
    fresh = write_toy_dataset(tmp_path / "fresh", scenes_train=0, scenes_val=2, seed=5)  # new houses only
    code, _, err = cli("evaluate", "--data", fresh, "--out", tmp_path / "r0")
    assert code == 1 and "no train pairs" in err
    code, stdout, _ = cli("evaluate", "--data", fresh, "--retrieval-data", toy, "--out", tmp_path / "r1", "--json")
    assert code == 0
    doc = json.loads((tmp_path / "r1" / "evaluation.json").read_text())
    bank = {r["target"] for r in open_dataset(toy).split("train")}
    assert doc["records"] and all(r["nn_top1"] in bank for r in doc["records"])
    # Scoring TRAIN pairs against a bank of those same pairs would let each find its own target.
    code, _, err = cli("evaluate", "--data", toy, "--split", "train", "--out", tmp_path / "r2")
    assert code == 1 and "its own target" in err
    other_size = write_toy_dataset(tmp_path / "other-size", scenes_train=1, scenes_val=1, res=48)
    code, _, err = cli("evaluate", "--data", fresh, "--retrieval-data", other_size, "--out", tmp_path / "r3")
    assert code == 1 and "maps of one size" in err
    other_palette = write_toy_dataset(tmp_path / "other-palette", scenes_train=1, scenes_val=1, palette="semexp")
    code, _, err = cli("evaluate", "--data", fresh, "--retrieval-data", other_palette, "--out", tmp_path / "r4")
    assert code == 1 and "uses palette" in err


def test_views_average_the_learned_beliefs_and_keep_the_sample(toy, tiny_categorical_checkpoint, tmp_path):
    base = EvaluateConfig(data=str(toy), checkpoint=str(tiny_categorical_checkpoint), variants=("plmd", "plmd_mode"),
                          steps=3, limit=2, examples=0)
    one = evaluate(base, tmp_path / "one")
    eight = evaluate(replace(base, views=8), tmp_path / "eight")
    assert eight["config"]["views"] == 8
    for a, b in zip(one["records"], eight["records"]):
        assert a["variants"]["plmd"]["psnr"] == b["variants"]["plmd"]["psnr"]  # one chain either way
    assert [r["variants"]["plmd_mode"]["psnr"] for r in one["records"]] != \
        [r["variants"]["plmd_mode"]["psnr"] for r in eight["records"]]
    with pytest.raises(PlmdError, match="views"):
        EvaluateConfig(data=str(toy), views=3)
