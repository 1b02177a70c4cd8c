"""The CLI frame and the foundation commands, run as a user runs them."""

import json

import numpy as np
import pytest

from plmd_cli import __version__
from plmd_cli.labelmap import labels_to_rgb, labels_to_tensor, load_palette, read_label_map, write_label_map
from tests.conftest import house_like_labels, run_cli


def test_version():
    r = run_cli("--version")
    assert r.returncode == 0 and __version__ in r.stdout


def test_palette_list_json_is_one_document_on_stdout():
    r = run_cli("palette", "list", "--json")
    assert r.returncode == 0
    names = {p["name"] for p in json.loads(r.stdout)["palettes"]}
    assert {"plmd", "semexp", "mpcat40"} <= names


def test_palette_show_writes_legend(tmp_path):
    out = tmp_path / "legend.png"
    r = run_cli("palette", "show", "semexp", "--out", out)
    assert r.returncode == 0, r.stderr
    from PIL import Image

    assert Image.open(out).size[1] > 15 * 22  # one row per colour


def test_convert_tensor_to_png_to_tensor_and_between_palettes(tmp_path):
    plmd = load_palette("plmd")
    labels = house_like_labels()
    np.save(tmp_path / "m.npy", labels_to_tensor(labels, plmd.n))
    assert run_cli("maps", "convert", tmp_path / "m.npy", tmp_path / "m.png").returncode == 0
    assert np.array_equal(read_label_map(tmp_path / "m.png", plmd), labels)
    r = run_cli("maps", "convert", tmp_path / "m.png", tmp_path / "s.png", "--to-palette", "semexp", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["to_palette"] == "semexp"
    semexp_labels = read_label_map(tmp_path / "s.png", load_palette("semexp"))
    assert np.array_equal(semexp_labels, labels)  # same categories, same order
    assert run_cli("maps", "convert", tmp_path / "s.png", tmp_path / "back.npz", "--palette", "semexp").returncode == 0
    assert np.array_equal(np.load(tmp_path / "back.npz")["map"], labels_to_tensor(labels, plmd.n))


def _bad_inputs(tmp_path):
    (tmp_path / "notimage.png").write_text("not an image")
    rgb = labels_to_rgb(house_like_labels(), load_palette("plmd"))
    rgb[3, 3] = (1, 2, 3)
    from PIL import Image

    Image.fromarray(rgb).save(tmp_path / "odd.png")
    np.save(tmp_path / "wrong.npy", np.zeros((5, 8, 8), np.float32))
    (tmp_path / "bad.json").write_text('{"name": "x"}')
    write_label_map(tmp_path / "ok.png", house_like_labels(), load_palette("plmd"))
    return {
        "missing file": ["maps", "convert", tmp_path / "nope.png", tmp_path / "o.png"],
        "not an image": ["maps", "convert", tmp_path / "notimage.png", tmp_path / "o.png"],
        "unknown colours": ["maps", "convert", tmp_path / "odd.png", tmp_path / "o.png"],
        "wrong channel count": ["maps", "convert", tmp_path / "wrong.npy", tmp_path / "o.png"],
        "malformed palette": ["maps", "convert", tmp_path / "ok.png", tmp_path / "o.png", "--palette", tmp_path / "bad.json"],
        "unknown palette": ["palette", "show", "nope"],
        "bad output type": ["maps", "convert", tmp_path / "ok.png", tmp_path / "o.gif"],
    }


@pytest.mark.parametrize(
    "case",
    ["missing file", "not an image", "unknown colours", "wrong channel count", "malformed palette", "unknown palette", "bad output type"],
)
def test_bad_input_exits_1_with_one_line_and_no_traceback(tmp_path, case):
    r = run_cli(*_bad_inputs(tmp_path)[case])
    assert r.returncode == 1, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) <= 3  # one sentence (rich may wrap it)
    assert r.stderr.startswith("error:")
    assert not (tmp_path / "o.png").exists()


def test_usage_error_exits_2():
    r = run_cli("maps", "convert")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
