"""Issue 14 from the command line: exported SemExp / PONI maps through scenes, maps, complete,
localize and collect, and one clear sentence for each kind of bad input."""

import json

import numpy as np
import pytest
from PIL import Image

from plmd_cli.labelmap import UNKNOWN, load_palette, read_label_map


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A small procedural house exported as semexp16 .npy, semexp16 .npz and poni23 .npz."""
    from plmd_cli.cli.app import main
    from plmd_cli.world import generate_house

    d = tmp_path_factory.mktemp("exported")

    generate_house(1).save(d / "house.json")
    for layout, name in (("semexp16", "house.npy"), ("semexp16", "house.npz"), ("poni23", "poni.npz")):
        try:
            main(["scenes", "export", str(d / "house.json"), "--layout", layout, "--out", str(d / name)])
        except SystemExit as e:
            assert not e.code
    return d


def test_export_then_show_reports_quality(exported, cli, tmp_path):
    r = cli("scenes", "show", exported / "house.npy", "--out", tmp_path / "show.png", "--json")
    assert r.code == 0, r.err
    q = json.loads(r.out)["quality"]
    assert q["pieces"] >= 1 and 0.3 < q["navigable_share"] < 0.8 and q["eroded_m"] == 0.18
    r = cli("scenes", "export", exported / "house.json", "--layout", "semexp16", "--out", tmp_path / "x.npy",
            "--speckle", "0.1", "--seed", "3", "--json")
    out = json.loads(r.out)
    assert out["shape"][0] == 16 and out["layout"] == "semexp16" and out["metres_per_pixel"] == 0.05
    r = cli("scenes", "export", exported / "house.json", "--out", tmp_path / "x.png")
    assert r.code == 1 and ".npy or .npz" in r.err


def test_complete_an_exported_house_with_no_other_flag(exported, tmp_path, cli):
    r = cli("complete", exported / "house.npy", "--out", tmp_path / "pred.png")
    assert r.code == 0, r.err
    with Image.open(tmp_path / "pred.png") as im:
        assert im.format == "PNG" and im.mode == "RGB"
    pal = load_palette("plmd")
    pred = read_label_map(tmp_path / "pred.png", pal)
    r = cli("maps", "convert", exported / "house.npy", tmp_path / "in.png", "--json")
    assert r.code == 0, r.err
    before = read_label_map(tmp_path / "in.png", pal)
    seen = before != UNKNOWN
    assert pred.shape == before.shape and (pred[seen] == before[seen]).all()


def test_maps_info_and_convert_state_layout_scale_and_category_mapping(exported, cli, tmp_path):
    r = cli("maps", "info", exported / "house.npz", "--palette", "mpcat40", "--json")
    info = json.loads(r.out)
    assert info["layout"] == "semexp16" and info["metres_per_pixel"] == 0.05 and info["scale_source"] == "file"
    assert info["renamed_categories"]["couch"] == "sofa" and info["renamed_categories"]["tv"] == "tv_monitor"
    r = cli("maps", "convert", exported / "poni.npz", tmp_path / "p.npz", "--json")
    out = json.loads(r.out)
    assert out["layout"] == "poni23" and out["unmapped_categories"] == {}  # the house has only plmd categories
    z = np.load(tmp_path / "p.npz")
    assert float(z["metres_per_pixel"]) == 0.05 and z["map"].shape[0] == 19
    r = cli("maps", "layouts", "--json")
    assert [x["name"] for x in json.loads(r.out)["layouts"]] == ["semexp16", "poni17", "poni23", "tensor"]


def test_unmapped_categories_become_obstacle_and_are_named(cli, tmp_path):
    m = np.zeros((23, 40, 40), np.uint8)
    m[0, 5:35, 5:35] = 1
    m[2 + 15, 10:14, 10:20] = 1  # bathtub: not a plmd category
    m[0, 10:14, 10:20] = 0
    np.save(tmp_path / "poni.npy", m)
    r = cli("maps", "convert", tmp_path / "poni.npy", tmp_path / "poni.png")
    assert r.code == 0 and "bathtub (40 cells)" in r.err and "obstacle" in r.err


def test_localize_uses_the_maps_own_scale_and_origin(exported, cli):
    r = cli("localize", exported / "house.npz", "--goal", "sofa", "--from", "3,3", "--json")
    assert r.code == 0, r.err
    out = json.loads(r.out)
    assert out["metres_per_pixel"] == 0.05 and out["found"]
    best = out["candidates"][0]
    z = np.load(exported / "house.npz")
    ox, oy = z["origin"]
    assert best["world_xy"][0] == pytest.approx(ox + (best["col"] + 0.5) * 0.05)
    assert best["world_xy"][1] == pytest.approx(oy + (best["row"] + 0.5) * 0.05)


def test_collect_scene_dir_reports_scene_quality(exported, cli, tmp_path):
    d = tmp_path / "maps"
    d.mkdir()
    (d / "house.npy").write_bytes((exported / "house.npy").read_bytes())
    r = cli("collect", "--scene-dir", d, "--out", tmp_path / "data", "--steps", "30", "--every", "15",
            "--resolution", "32", "--min-pixels", "10", "--json")
    assert r.code == 0, r.err
    q = json.loads(r.out)["scene_quality"]["house"]
    assert q["navigable_m2"] > 20


@pytest.mark.parametrize("case, args, needle", [
    ("channels", ["maps", "info", "{seven}"], "7 channels, which matches no registered layout"),
    ("name", ["maps", "info", "{house}", "--layout", "semexp17"], "unknown layout 'semexp17'"),
    ("count", ["complete", "{house}", "--out", "{tmp}/p.png", "--layout", "poni17"], "16 channels but layout 'poni17'"),
    ("json", ["scenes", "show", "{house}", "--out", "{tmp}/s.png", "--layout", "{badjson}"], "exactly one of"),
    ("scale", ["scenes", "show", "{noscale}", "--out", "{tmp}/s.png"], "pass --metres-per-pixel"),
    ("split", ["collect", "--scenes", "1", "--out", "{tmp}/d", "--split-file", "{tmp}/nope.txt"], "does not exist"),
])
def test_bad_inputs_get_one_sentence_naming_the_fix(case, args, needle, exported, cli, tmp_path):
    np.save(tmp_path / "seven.npy", np.zeros((7, 8, 8)))
    (tmp_path / "bad.json").write_text(json.dumps({"channels": ["wall", "sofa"]}))
    m = np.zeros((2, 40, 40), np.uint8)
    m[0, 5:35, 5:35] = 1
    np.savez(tmp_path / "noscale.npz", map=m, layout=np.asarray(json.dumps({"channels": ["navigable", "sofa"]})))
    subs = {"{seven}": tmp_path / "seven.npy", "{house}": exported / "house.npy", "{tmp}": tmp_path,
            "{badjson}": tmp_path / "bad.json", "{noscale}": tmp_path / "noscale.npz"}
    argv = []
    for a in args:
        for k, v in subs.items():
            a = a.replace(k, str(v))
        argv.append(a)
    r = cli(*argv)
    assert r.code == 1, (r.out, r.err)
    err = " ".join(r.err.split())  # rich wraps long lines on stderr
    assert needle in err, err
    assert err.startswith("error:") and err.count("error:") == 1
