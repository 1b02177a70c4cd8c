"""Array layouts: the registry, detection, files, category names and partial maps."""

import json

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    OBSTACLE,
    category_labels,
    get_layout,
    labels_to_tensor,
    list_layouts,
    load_palette,
    palette_from_dict,
    partial_to_labels,
    read_label_map,
    read_layout_array,
    tensor_to_labels,
)
from plmd_cli.labelmap.layouts import SEMEXP_CATEGORIES, detect_layout
from tests.conftest import house_like_labels

PLMD = load_palette("plmd")


def _one_sentence(e) -> str:
    msg = str(e.value)
    assert "\n" not in msg and msg.count(". ") == 0, msg
    return msg


def test_registry_names_channels_scale_and_erosion():
    assert list_layouts() == ["semexp16", "poni17", "poni23", "tensor"]
    semexp = get_layout("semexp16", PLMD)
    assert semexp.channels == ("navigable", *SEMEXP_CATEGORIES) and semexp.kind == "topdown"
    assert semexp.metres_per_pixel == 0.05 and semexp.navigable_eroded_m == 0.18
    poni = get_layout("poni17", PLMD)
    assert poni.channels[:3] == ("navigable", "wall", "chair") and poni.n_channels == 17
    assert get_layout("poni23", PLMD).n_channels == 23
    tensor = get_layout("tensor", PLMD)
    assert tensor.n_channels == PLMD.n + 4 and tensor.kind == "partial" and tensor.metres_per_pixel is None


@pytest.mark.parametrize("channels, name", [(16, "semexp16"), (17, "poni17"), (23, "poni23"), (19, "tensor")])
def test_detection_by_channel_count(channels, name):
    assert detect_layout((channels, 8, 8), PLMD).name == name


def test_detection_errors_name_the_fix():
    with pytest.raises(PlmdError) as e:
        detect_layout((7, 8, 8), PLMD, "m.npy")
    msg = _one_sentence(e)
    assert "m.npy" in msg and "7 channels" in msg and "--layout" in msg and "semexp16: 16" in msg
    with pytest.raises(PlmdError, match="channel-last"):
        detect_layout((200, 100, 16), PLMD, "m.npy")
    # a palette of 12 categories makes its tensor 16 channels, like semexp16: ambiguous
    cats = [{"name": f"c{i}", "color": [20 * i, 255 - 20 * i, 40]} for i in range(12)]
    small = palette_from_dict({"name": "small", "reserved": {"unknown": [255, 255, 255], "free": [200, 200, 200],
                                                             "obstacle": [64, 64, 64]}, "categories": cats})
    with pytest.raises(PlmdError) as e:
        detect_layout((16, 8, 8), small, "m.npy")
    assert "semexp16, tensor" in _one_sentence(e) and "--layout" in str(e.value)


def test_files_keys_scale_origin_and_stored_layouts(tmp_path):
    arr = np.zeros((16, 10, 12), np.uint8)
    arr[0, 2:8, 2:9] = 1
    np.savez(tmp_path / "a.npz", semmap=arr, metres_per_pixel=0.1, origin=np.array([1.5, -2.0]))
    a = read_layout_array(tmp_path / "a.npz", PLMD)
    assert a.layout.name == "semexp16" and a.metres_per_pixel == 0.1 and a.scale_source == "file"
    assert a.origin == (1.5, -2.0)
    np.savez(tmp_path / "b.npz", whatever=arr)  # the only array, under any key
    b = read_layout_array(tmp_path / "b.npz", PLMD)
    assert b.metres_per_pixel == 0.05 and b.scale_source == "layout" and b.origin == (0.0, 0.0)
    spec = {"name": "mine", "channels": ["navigable"] + [f"thing{i}" for i in range(15)]}
    np.savez(tmp_path / "c.npz", map=arr, layout=np.asarray(json.dumps(spec)))
    c = read_layout_array(tmp_path / "c.npz", PLMD)
    assert c.layout.name == "mine" and c.metres_per_pixel is None and c.scale_source == "none"
    np.savez(tmp_path / "d.npz", map=arr[:4], categories=np.array(["chair", "bed", "sofa"]), resolution=0.05)
    d = read_layout_array(tmp_path / "d.npz", PLMD)
    assert d.layout.channels == ("navigable", "chair", "bed", "sofa") and d.metres_per_pixel == 0.05
    np.savez(tmp_path / "e.npz", one=arr, two=arr)
    with pytest.raises(PlmdError, match="under the key `map`"):
        read_layout_array(tmp_path / "e.npz", PLMD)
    np.savez(tmp_path / "f.npz", map=arr, metres_per_pixel=5.0)
    with pytest.raises(PlmdError, match="not a cell size"):
        read_layout_array(tmp_path / "f.npz", PLMD)
    np.save(tmp_path / "g.npy", np.zeros((17, 10, 12)))
    with pytest.raises(PlmdError) as e:
        read_layout_array(tmp_path / "g.npy", PLMD, layout="semexp16")
    assert "17 channels but layout 'semexp16' has 16" in _one_sentence(e)
    np.save(tmp_path / "h.npy", np.zeros((10, 12)))
    with pytest.raises(PlmdError, match="np.eye"):
        read_layout_array(tmp_path / "h.npy", PLMD)


def test_json_layout_files_and_their_errors(tmp_path):
    good = tmp_path / "mine.json"
    good.write_text(json.dumps({"name": "mine", "metres_per_pixel": 0.1, "navigable_eroded_m": 0.2,
                                "channels": ["Navigable", "wall", "sofa", "ignore"]}))
    lay = get_layout(good, PLMD)
    assert lay.channels == ("navigable", "wall", "sofa", "ignore") and lay.categories() == [(2, "sofa")]
    bad = {
        "nofloor.json": ({"channels": ["wall", "sofa"]}, "exactly one of"),
        "extra.json": ({"channels": ["navigable"], "cell": 5}, "unknown field"),
        "chans.json": ({"channels": "navigable"}, "list of role"),
        "scale.json": ({"channels": ["navigable"], "metres_per_pixel": "5cm"}, "number of metres"),
        "broken.json": (None, "not valid JSON"),
    }
    for name, (data, needle) in bad.items():
        p = tmp_path / name
        p.write_text("{" if data is None else json.dumps(data))
        with pytest.raises(PlmdError) as e:
            get_layout(p, PLMD)
        assert needle in str(e.value) and name in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(PlmdError) as e:
        get_layout("semexp15", PLMD)
    assert "unknown layout 'semexp15'" in str(e.value) and "poni17" in str(e.value)


def test_category_names_map_by_alias_and_report_the_rest():
    mp = load_palette("mpcat40")
    labels, renamed, unmapped = category_labels(list(SEMEXP_CATEGORIES), mp)
    assert renamed["couch"] == "sofa" and renamed["tv"] == "tv_monitor" and renamed["potted plant"] == "plant"
    assert not unmapped and labels[0] == CATEGORY_BASE + mp.category_index("chair")
    poni = get_layout("poni23", PLMD)
    labels, renamed, unmapped = category_labels([n for _, n in poni.categories()], PLMD)
    assert renamed["sofa"] == "couch" and renamed["tv_monitor"] == "tv"
    assert "bathtub" in unmapped and "cabinet" in unmapped and OBSTACLE in labels


def test_partial_maps_decode_like_the_tensor(tmp_path):
    labels = house_like_labels(40, 48)
    tensor = labels_to_tensor(labels, PLMD.n)
    assert (partial_to_labels(tensor, get_layout("tensor", PLMD), PLMD) == tensor_to_labels(tensor)).all()
    # another stack's channel order (SemExp's agent map puts categories last) and a category plmd lacks
    spec = {"name": "agent", "channels": ["obstacle", "explored", "agent", "past", "bed", "bathtub"]}
    lay = get_layout(_write(tmp_path / "agent.json", spec), PLMD)
    arr = np.zeros((6, 4, 4), np.float32)
    arr[1] = 1.0
    arr[0, 0, 0] = arr[4, 1, 1] = arr[5, 2, 2] = 1.0
    out = partial_to_labels(arr, lay, PLMD)
    assert out[0, 0] == OBSTACLE and out[1, 1] == CATEGORY_BASE + PLMD.category_index("bed")
    assert out[2, 2] == OBSTACLE and out[3, 3] == 1  # bathtub -> obstacle; the rest explored free


def test_read_label_map_reads_tensors_and_points_top_down_maps_elsewhere(tmp_path):
    labels = house_like_labels(40, 48)
    np.save(tmp_path / "t.npy", labels_to_tensor(labels, PLMD.n))
    assert (read_label_map(tmp_path / "t.npy", PLMD) == labels).all()
    np.save(tmp_path / "s.npy", np.zeros((16, 8, 8), np.uint8))
    with pytest.raises(PlmdError, match="read_map_labels"):
        read_label_map(tmp_path / "s.npy", PLMD)


def _write(path, data):
    path.write_text(json.dumps(data))
    return path
