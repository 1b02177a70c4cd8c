"""Issue 14: map scale and named splits end to end (--from-maps, collect), and configs of runs
that use neither stay as they were."""

import json

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.collect import CollectConfig, collect
from plmd_cli.data.crop import View, crop_side_cells
from plmd_cli.data.from_maps import FromMapsConfig, import_maps
from plmd_cli.data.pairs import read_split_file
from plmd_cli.data.store import open_dataset
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN, load_palette, write_label_map

PLMD = load_palette("plmd")
BED = CATEGORY_BASE + PLMD.category_index("bed")
RES = 64


def _house() -> np.ndarray:
    """A 10 m x 10 m room at 5 cm (200 x 200 cells) with a bed on the far right."""
    labels = np.full((200, 200), FREE, np.int16)
    labels[:3], labels[-3:], labels[:, :3], labels[:, -3:] = OBSTACLE, OBSTACLE, OBSTACLE, OBSTACLE
    labels[95:105, 150:160] = BED
    return labels


def _episode(folder, final_as=None):
    folder.mkdir(parents=True, exist_ok=True)
    full = _house()
    snap = full.copy()
    snap[:, 100:] = UNKNOWN
    write_label_map(folder / "step_0025.png", snap, PLMD)
    if final_as is None:
        write_label_map(folder / "final.png", full, PLMD)
    else:
        final_as(folder, full)
    return full


def _records(out):
    return open_dataset(out).records


def test_from_maps_scale_makes_goal_hits_true_distances(tmp_path):
    from plmd_cli.report.metrics import goal_hit

    full = _episode(tmp_path / "maps" / "room" / "ep0")
    import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10, val_fraction=0.0,
                               metres_per_pixel=0.05), tmp_path / "d")
    ds = open_dataset(tmp_path / "d")
    (rec,) = ds.records
    side = crop_side_cells(full != UNKNOWN, View(), 2)
    assert ds.metres_per_pixel(rec) == (round(side * 0.05 / RES, 6), "pair")
    mpp = ds.metres_per_pixel(rec)[0]
    target = ds.read(rec, "target")
    rows, cols = np.nonzero(target == BED)
    # a goal guessed 1.5 m (true metres) left of the bed, on the bed's middle row
    r, c = int(rows.mean()), int(cols.min() - round(1.5 / mpp))
    assert not goal_hit((r, c), target, BED, mpp)  # a miss at the true scale...
    assert goal_hit((r, c), target, BED, 0.05)  # ...that the old 5 cm assumption counted as a hit
    assert goal_hit((r, int(cols.min() - round(0.6 / mpp))), target, BED, mpp)


def test_scale_precedence_file_folder_flag_layout(tmp_path):
    src = tmp_path / "maps"
    _episode(src / "plain" / "ep0")  # PNGs state nothing: the flag, or nothing
    _episode(src / "folder" / "ep0")
    (src / "folder" / "scale.json").write_text(json.dumps({"metres_per_pixel": 0.1}))  # scene folder

    def npz(folder, full):  # the final map states its own scale (and is a tensor)
        from plmd_cli.labelmap import labels_to_tensor
        np.savez(folder / "final.npz", map=labels_to_tensor(full, PLMD.n), metres_per_pixel=0.02)

    _episode(src / "file" / "ep0", npz)
    (src / "file" / "ep0" / "scale.json").write_text(json.dumps({"metres_per_pixel": 0.1}))

    def semexp(folder, full):  # a SemExp-layout final map: the layout's 5 cm
        from plmd_cli.labelmap.layouts import SEMEXP_CATEGORIES
        arr = np.zeros((16, *full.shape), np.uint8)
        arr[0] = full == FREE
        arr[1 + SEMEXP_CATEGORIES.index("bed")] = full == BED
        np.save(folder / "final.npy", arr)

    _episode(src / "semexp" / "ep0", semexp)
    res = import_maps(FromMapsConfig(source=str(src), resolution=RES, min_pixels=10), tmp_path / "a")
    scale = {r["scene"]: r.get("metres_per_pixel") for r in _records(tmp_path / "a")}
    side = 204  # the 200-cell room plus the 2-cell crop margin each side
    assert scale["plain"] is None and res["unscaled_episodes"] == ["plain/ep0"]
    assert scale["folder"] == round(side * 0.1 / RES, 6)
    assert scale["file"] == round(side * 0.02 / RES, 6)
    assert scale["semexp"] == pytest.approx(side * 0.05 / RES, abs=2e-3)  # its map decodes to its own crop
    res = import_maps(FromMapsConfig(source=str(src), resolution=RES, min_pixels=10, metres_per_pixel=0.04),
                      tmp_path / "b")
    scale = {r["scene"]: r.get("metres_per_pixel") for r in _records(tmp_path / "b")}
    assert scale["plain"] == round(side * 0.04 / RES, 6) and res["unscaled_episodes"] == []
    assert scale["folder"] == round(side * 0.1 / RES, 6)  # the folder's scale.json beats the flag
    assert scale["semexp"] == pytest.approx(side * 0.04 / RES, abs=2e-3)  # the flag beats a layout default
    (src / "plain" / "scale.json").write_text('{"metres_per_pixel": "5 cm"}')
    with pytest.raises(PlmdError, match="scale.json: metres_per_pixel must be"):
        import_maps(FromMapsConfig(source=str(src), resolution=RES, min_pixels=10), tmp_path / "c")


def test_evaluate_refuses_unscaled_pairs_and_scores_scaled_ones(tmp_path):
    from plmd_cli.report.evaluate import EvaluateConfig, evaluate

    for s in range(2):
        _episode(tmp_path / "maps" / f"room{s}" / "ep0")
    import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10), tmp_path / "u")
    with pytest.raises(PlmdError, match="do not record their map scale"):
        evaluate(EvaluateConfig(data=str(tmp_path / "u"), variants=("free",), examples=0), tmp_path / "eu")
    import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10, metres_per_pixel=0.05),
                tmp_path / "s")
    doc = evaluate(EvaluateConfig(data=str(tmp_path / "s"), variants=("free",), examples=0), tmp_path / "es")
    assert doc["metres_per_pixel_source"] == ["pair"]
    assert all(r["metres_per_pixel"] == round(204 * 0.05 / RES, 6) for r in doc["records"])


def test_split_file_names_the_held_out_scenes(tmp_path):
    for s in range(3):
        _episode(tmp_path / "maps" / f"scene{s}" / "ep0")
    split = tmp_path / "val.txt"
    split.write_text("# held out\nscene1\n\n")
    assert read_split_file(split) == ("scene1",)
    import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10,
                               val_scenes=read_split_file(split)), tmp_path / "d")
    meta = json.loads((tmp_path / "d" / "dataset.json").read_text())
    assert meta["scenes"] == {"scene0": "train", "scene1": "val", "scene2": "train"}
    assert meta["config"]["val_scenes"] == ["scene1"]
    split.write_text("scene1\nscen2\n")
    with pytest.raises(PlmdError) as e:
        import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10,
                                   val_scenes=read_split_file(split)), tmp_path / "e", split_source=f"--split-file {split}")
    assert "scen2" in str(e.value) and "val.txt" in str(e.value) and "scene0" in str(e.value)
    (tmp_path / "empty.txt").write_text("# nothing\n")
    with pytest.raises(PlmdError, match="names no scenes"):
        read_split_file(tmp_path / "empty.txt")


def test_collect_split_file_on_procedural_houses(tmp_path):
    cfg = CollectConfig(scenes=2, seed=3, steps=30, every=10, resolution=32, min_pixels=10,
                        val_scenes=("house-000003",))
    collect(cfg, tmp_path / "d")
    meta = json.loads((tmp_path / "d" / "dataset.json").read_text())
    assert meta["scenes"] == {"house-000003": "val", "house-000004": "train"}
    with pytest.raises(PlmdError, match="house-000009"):
        collect(CollectConfig(scenes=2, seed=3, steps=30, every=10, val_scenes=("house-000009",)), tmp_path / "e")
    with pytest.raises(PlmdError, match="procedural houses need neither"):
        collect(CollectConfig(scenes=2, metres_per_pixel=0.05), tmp_path / "f")


def test_configs_of_runs_without_the_new_options_are_unchanged():
    """collect_config.json of existing runs must still match, or they would refuse to resume."""
    old_collect = {"augment", "crop_margin", "episodes_per_scene", "every", "explore", "mapper", "min_pixels",
                   "palette", "resolution", "scene_dir", "scenes", "seed", "semantics", "steps", "val_fraction"}
    assert set(CollectConfig().to_dict()) == old_collect
    assert set(CollectConfig(scene_dir="x", layout="semexp16").to_dict()) == old_collect | {"layout"}
    old_maps = {"from_maps", "source", "seed", "resolution", "palette", "augment", "min_pixels", "val_fraction",
                "snap_colors", "crop_margin"}
    assert set(FromMapsConfig(source="x").to_dict()) == old_maps
    assert set(FromMapsConfig(source="x", metres_per_pixel=0.05).to_dict()) == old_maps | {"metres_per_pixel"}


def test_exported_house_through_from_maps_is_measured_at_its_true_scale(tmp_path):
    """Issue 14, must show: an exported procedural house through --from-maps with the scale given;
    goal-hit distances (and areas) on the pairs come out in true metres."""
    from plmd_cli.report.metrics import goal_hit
    from plmd_cli.world import generate_house, scene_from_house
    from plmd_cli.world.topdown import export_layout
    from plmd_cli.world.topdown_layers import read_map_labels

    src = scene_from_house(generate_house(1))
    arr, _ = export_layout(src, "semexp16", seed=0)
    ep = tmp_path / "maps" / "house1" / "ep0"
    ep.mkdir(parents=True)
    np.save(ep / "final.npy", arr)
    full = read_map_labels(ep / "final.npy", PLMD).labels
    for k, t in enumerate((100, 200)):  # the agent has seen the left part, then more
        snap = full.copy()
        snap[:, full.shape[1] * (k + 1) // 3:] = UNKNOWN
        write_label_map(ep / f"step_{t:04d}.png", snap, PLMD)
    import_maps(FromMapsConfig(source=str(tmp_path / "maps"), resolution=RES, min_pixels=10, metres_per_pixel=0.05),
                tmp_path / "d")
    ds = open_dataset(tmp_path / "d")
    truth_bed_m2 = (src.topdown_labels(PLMD) == BED).sum() * 0.05 ** 2
    for rec in ds.records:
        mpp, where = ds.metres_per_pixel(rec)
        assert where == "pair" and mpp > 0.1  # a ~10 m house in 64 px: far from the 5 cm default
        target = ds.read(rec, "target")
        assert (target == BED).sum() * mpp ** 2 == pytest.approx(truth_bed_m2, rel=0.15)
        rows, cols = np.nonzero(target == BED)
        r, c = int(np.median(rows)), int(cols.min() - round(1.5 / mpp))
        assert not goal_hit((r, c), target, BED, mpp) and goal_hit((r, c), target, BED, 0.05)
