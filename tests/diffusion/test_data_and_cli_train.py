"""Synthetic dataset writer, the torch Dataset over the dataset format, and `plmd train` exit codes."""

import json

import numpy as np
import pytest
import torch

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import read_jsonl, sha256_file
from plmd_cli.data.store import open_dataset
from plmd_cli.data.synthetic import (
    SyntheticConfig,
    synthetic_house,
    synthetic_pair,
    write_dataset,
)
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.device import cpu_supports_bf16
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    FREE,
    OBSTACLE,
    UNKNOWN,
    load_palette,
    read_label_map,
)

PAL = load_palette("plmd")


def test_synthetic_maps_are_seeded_and_house_like():
    a = synthetic_house(np.random.default_rng(5), PAL, SyntheticConfig(resolution=48))
    b = synthetic_house(np.random.default_rng(5), PAL, SyntheticConfig(resolution=48))
    np.testing.assert_array_equal(a, b)
    assert {UNKNOWN, FREE, OBSTACLE} <= set(np.unique(a)) and a.max() >= CATEGORY_BASE
    target, inp = synthetic_pair(np.random.default_rng(6), PAL, SyntheticConfig(resolution=48))
    seen = inp != UNKNOWN
    assert 0 < seen.mean() < (target != UNKNOWN).mean()
    np.testing.assert_array_equal(inp[seen], target[seen])


def test_written_dataset_follows_the_format(tmp_path):
    root = write_dataset(tmp_path / "ds", scenes=3, pairs_per_scene=2, cfg=SyntheticConfig(resolution=16), seed=1)
    again = write_dataset(tmp_path / "ds2", scenes=3, pairs_per_scene=2, cfg=SyntheticConfig(resolution=16), seed=1)
    info = open_dataset(root, palette="plmd").meta
    assert info["counts"]["train"] + info["counts"]["val"] == 6 and info["resolution"] == 16
    recs = read_jsonl(root / "manifest.jsonl")
    assert info["manifest_sha256"] == sha256_file(root / "manifest.jsonl")
    assert {r["split"] for r in recs} == {"train", "val"}
    assert not {r["scene"] for r in recs if r["split"] == "train"} & {r["scene"] for r in recs if r["split"] == "val"}
    for r in recs:
        assert sha256_file(root / r["input"]) == r["sha256"]["input"]
        assert (root / r["input"]).read_bytes() == (again / r["input"]).read_bytes()  # same seed, same bytes
        inp, tgt = read_label_map(root / r["input"], PAL), read_label_map(root / r["target"], PAL)
        m = inp != UNKNOWN
        np.testing.assert_array_equal(inp[m], tgt[m])


def test_torch_dataset_items(tiny_dataset):
    ds = LabelMapPairs(tiny_dataset, split="val")
    item = ds[0]
    assert item["s_gt"].shape == (3, 16, 16) and item["c_m"].dtype == torch.float32
    assert item["mask"].shape == (1, 16, 16)
    unknown = item["mask"][0] == 0
    assert torch.all(item["s_m"][:, unknown] == 1) and torch.all(item["c_m"][:, unknown] == 1)  # white holes
    assert torch.equal(item["mask"][0].bool(), item["input"] != UNKNOWN)
    assert len(LabelMapPairs(tiny_dataset, split=None)) == len(ds) + len(LabelMapPairs(tiny_dataset))
    assert LabelMapPairs(tiny_dataset, resolution=32)[0]["target"].shape == (32, 32)


def test_dataset_mismatches_are_plmd_errors(tiny_dataset, tmp_path):
    with pytest.raises(PlmdError, match="palette"):
        open_dataset(tiny_dataset, palette="semexp")
    bad = tmp_path / "bad"
    bad.mkdir()
    with pytest.raises(PlmdError, match="dataset.json"):
        open_dataset(bad)
    info = json.loads((tiny_dataset / "dataset.json").read_text())
    (bad / "dataset.json").write_text(json.dumps({**info, "format_version": 99}))
    with pytest.raises(PlmdError, match="version"):
        open_dataset(bad)
    (bad / "dataset.json").write_text(json.dumps({**info, "palette_sha256": "f" * 64}))
    with pytest.raises(PlmdError, match="sha256"):
        open_dataset(bad)




def test_cli_train_then_resume_and_errors(tiny_dataset, tmp_path, cli):
    out = tmp_path / "ck"
    args = ["train", "--data", str(tiny_dataset), "--out", str(out), "--arch", "tiny", "--T", "10",
            "--batch-size", "2", "--val-steps", "2", "--json"]
    cap = cli(*args + ["--steps", "2"])
    code = cap.code
    assert code == 0, cap.err
    res = json.loads(cap.out)
    assert res["stages"]["obstacle"]["steps_done"] == 2 and res["stages"]["semantic"]["done"]
    # It says which arithmetic it chose: fp32 on a CPU without native bf16 is several times slower.
    assert ("training on cpu in bf16" if cpu_supports_bf16() else
            "training on cpu in fp32 (this CPU has no native bf16") in " ".join(cap.err.split()), cap.err
    cap = cli(*args + ["--steps", "3", "--resume"])
    code = cap.code
    assert code == 0, cap.err
    stages = json.loads(cap.out)["stages"]
    assert stages["semantic"]["steps_done"] == 3 and stages["obstacle"]["steps_done"] == 2  # G_phi stays frozen
    for bad in (["--variant", "nope"], ["--stage", "nope"], ["--variant", "ir-sde", "--stage", "obstacle"],
                ["--device", "cuda:7"] if not torch.cuda.is_available() else ["--variant", "nope"]):
        cap = cli(*args[:-1] + ["--steps", "1", "--out", str(tmp_path / "x")] + bad)
        code = cap.code
        assert code == 1 and "Traceback" not in cap.err, (bad, cap.err)
    cap = cli("train", "--data", tmp_path, "--out", tmp_path / "y")
    code = cap.code
    assert code == 1 and "dataset.json" in cap.err
    # Resuming into a folder trained with another configuration is refused.
    cap = cli(*args[:-1] + ["--steps", "4", "--resume", "--fusion", "cnn"])
    code = cap.code
    assert code == 1 and "configuration" in cap.err


def test_cli_train_config_file_with_flag_override(tiny_dataset, tmp_path, cli):
    toml = tmp_path / "train.toml"
    toml.write_text(f'[train]\ndata = "{tiny_dataset}"\nout = "{tmp_path / "ck"}"\narch = "tiny"\nT = 10\n'
                    'steps = 5\nbatch_size = 2\nval_steps = 2\nvariant = "ir-sde"\n')
    cap = cli("train", "--config", toml, "--steps", "2", "--json")
    code = cap.code
    assert code == 0, cap.err
    res = json.loads(cap.out)
    assert res["variant"] == "ir-sde" and res["stages"]["semantic"]["steps_done"] == 2  # the flag won
    saved = json.loads((tmp_path / "ck" / "config.json").read_text())
    assert saved["training"]["train_config"]["model"]["T"] == 10 and saved["model"]["arch"] == "tiny"
    toml.write_text('steps = "many"\n')
    cap = cli("train", "--config", toml)
    code = cap.code
    assert code == 1 and "steps" in cap.err
    toml.write_text('stepz = 3\n')
    cap = cli("train", "--config", toml)
    code = cap.code
    assert code == 1 and "stepz" in cap.err


def test_truth_supervision_keeps_observed_cells_and_takes_the_true_layout_elsewhere(tmp_path):
    from tests.report.toydata import write_toy_dataset

    root = write_toy_dataset(tmp_path / "d", scenes_train=1, scenes_val=1)
    by_target = LabelMapPairs(root, split=None)
    by_truth = LabelMapPairs(root, split=None, supervision="truth")
    differs = False
    for i in range(len(by_truth)):
        goal, inp = by_truth.labels(i)
        truth = read_label_map(root / by_truth.records[i]["truth"], PAL)
        seen = inp != UNKNOWN
        np.testing.assert_array_equal(goal[seen], inp[seen])
        np.testing.assert_array_equal(goal[~seen], truth[~seen])
        differs |= not np.array_equal(goal, by_target.labels(i)[0])
    assert differs  # the toy targets miss columns that the truth has
    with pytest.raises(PlmdError, match="supervision"):
        LabelMapPairs(root, supervision="oracle")
