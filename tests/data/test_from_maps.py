"""--from-maps: saved label-map sequences become a dataset in the standard format."""

import json

import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.from_maps import FromMapsConfig, find_episodes, import_maps
from plmd_cli.data.store import open_dataset
from plmd_cli.labelmap import UNKNOWN, load_palette, write_label_map
from tests.conftest import house_like_labels


def make_episode(folder, seed, with_truth=False):
    pal = load_palette("plmd")
    full = house_like_labels(64, 80, seed=seed)
    full[full == UNKNOWN] = 1
    for k, t in enumerate((25, 50, 75)):
        snap = full.copy()
        snap[:, 20 + 20 * k :] = UNKNOWN
        write_label_map(folder / f"step_{t:04d}.png", snap, pal)
    write_label_map(folder / "final.png", full, pal)
    if with_truth:
        write_label_map(folder / "truth.png", full, pal)
    return full


@pytest.fixture
def maps_dir(tmp_path):
    src = tmp_path / "maps"
    for s in range(3):
        for e in range(2):
            d = src / f"scene{s}" / f"ep{e}"
            d.mkdir(parents=True)
            make_episode(d, 10 * s + e, with_truth=(s == 0))
    return src


def test_import_writes_a_valid_dataset_split_by_scene(maps_dir, tmp_path):
    cfg = FromMapsConfig(source=str(maps_dir), resolution=32, min_pixels=10)
    res = import_maps(cfg, tmp_path / "data")
    ds = open_dataset(tmp_path / "data", verify=True)
    assert len(ds.records) == 18 == res["counts"]["train"] + res["counts"]["val"]
    scenes = {s: {r["split"] for r in ds.records if r["scene"] == s} for s in ("scene0", "scene1", "scene2")}
    assert all(len(v) == 1 for v in scenes.values())  # no scene in both splits
    assert ds.meta["counts"]["scenes_val"] == 1
    pair = ds.load_pair(ds.records[0])
    assert pair.input.shape == (32, 32)
    seen = pair.input != UNKNOWN
    assert (pair.input[seen] == pair.target[seen]).all()
    assert (pair.target != UNKNOWN).sum() > seen.sum()
    assert all(("truth" in r) == (r["scene"] == "scene0") for r in ds.records)


def test_rerun_is_a_no_op_and_bytes_are_stable(maps_dir, tmp_path):
    cfg = FromMapsConfig(source=str(maps_dir), resolution=32, min_pixels=10, augment=2)
    import_maps(cfg, tmp_path / "a")
    before = (tmp_path / "a" / "manifest.jsonl").read_bytes()
    res = import_maps(cfg, tmp_path / "a")
    assert res["ran_units"] == 0
    assert (tmp_path / "a" / "manifest.jsonl").read_bytes() == before
    import_maps(cfg, tmp_path / "b")
    assert (tmp_path / "b" / "manifest.jsonl").read_bytes() == before


def test_flat_layout_and_step_order(tmp_path):
    src = tmp_path / "flat" / "run7"
    src.mkdir(parents=True)
    make_episode(src, 1)
    (src / "final.png").rename(src / "step_0500.png")  # no final.png: the last step is the target
    eps = find_episodes(tmp_path / "flat")
    assert len(eps) == 1 and eps[0].scene == "run7"
    assert [s for s, _ in eps[0].snapshots] == [25, 50, 75] and eps[0].final.name == "step_0500.png"


def test_bad_sources_raise_one_clear_error(tmp_path):
    with pytest.raises(PlmdError, match="not a folder"):
        find_episodes(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PlmdError, match="no episode folders"):
        find_episodes(tmp_path / "empty")
    d = tmp_path / "bad" / "e0"
    d.mkdir(parents=True)
    (d / "a.png").write_bytes(b"not a png")
    (d / "b.png").write_bytes(b"not a png")
    with pytest.raises(PlmdError):
        import_maps(FromMapsConfig(source=str(tmp_path / "bad")), tmp_path / "out")


def test_changed_settings_refuse_to_mix(maps_dir, tmp_path):
    import_maps(FromMapsConfig(source=str(maps_dir), resolution=32, min_pixels=10), tmp_path / "d")
    with pytest.raises(PlmdError, match="other settings"):
        import_maps(FromMapsConfig(source=str(maps_dir), resolution=48, min_pixels=10), tmp_path / "d")
    meta = json.loads((tmp_path / "d" / "dataset.json").read_text())
    assert meta["resolution"] == 32


def test_cli_from_maps(maps_dir, tmp_path, cli):
    r = cli("collect", "--from-maps", maps_dir, "--out", tmp_path / "d", "--resolution", "32", "--min-pixels", "10", "--json")
    assert r.code == 0
    out = json.loads(r.out)
    assert out["counts"]["train"] + out["counts"]["val"] == 18
    r = cli("collect", "--from-maps", maps_dir, "--scene-dir", maps_dir, "--out", tmp_path / "e")
    assert r.code == 1 and "exclude each other" in r.err
