"""`plmd localize` end to end, in process (fast) with exit codes and no tracebacks."""

import json

import numpy as np
import pytest
from PIL import Image

from plmd_cli.labelmap import (
    CATEGORY_BASE,
    FREE,
    OBSTACLE,
    load_palette,
    write_label_map,
)


def make_map(tmp_path, palette="plmd", name="pred.png"):
    pal = load_palette(palette)
    g = np.full((64, 80), FREE, dtype=np.int16)
    g[:2, :] = OBSTACLE
    yy, xx = np.mgrid[:64, :80]
    bed = CATEGORY_BASE + pal.category_index("bed")
    g[(yy - 20) ** 2 + (xx - 60) ** 2 <= 36] = bed  # big bed at row 20, col 60
    g[(yy - 50) ** 2 + (xx - 10) ** 2 <= 9] = bed  # small bed near the bottom-left
    path = tmp_path / name
    write_label_map(path, g, pal)
    return path


@pytest.mark.parametrize("palette", ["plmd", "semexp"])
def test_json_output_ranks_candidates_in_image_pixels(tmp_path, cli, palette):
    path = make_map(tmp_path, palette)
    overlay = tmp_path / "overlay.png"
    code, out, _ = cli("localize", path, "--goal", "bed", "--palette", palette, "--overlay", overlay, "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["found"] and len(doc["candidates"]) == 2
    best = doc["candidates"][0]
    assert (best["row"], best["col"]) == (20, 60)
    assert set(best["terms"]) == {"density", "size", "distance"} and best["size"] > 100
    img = np.asarray(Image.open(overlay))
    assert img.shape[0] >= 512 and img.shape[2] == 3


def test_from_and_weights_pick_the_near_cluster(tmp_path, cli):
    path = make_map(tmp_path)
    code, out, _ = cli("localize", path, "--goal", "bed", "--from", "10,50", "--weights", "0,0,1", "--json")
    assert code == 0
    best = json.loads(out)["candidates"][0]
    assert (best["row"], best["col"]) == (50, 10) and best["distance"] == 0.0


def test_metres_per_pixel_adds_world_coordinates(tmp_path, cli):
    path = make_map(tmp_path)
    code, out, _ = cli("localize", path, "-g", "bed", "--metres-per-pixel", "0.1", "--from", "1.05,5.05", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["reference_rc"] == pytest.approx([50.5, 10.5])
    best = doc["candidates"][0]
    assert best["world_xy"] == pytest.approx([(best["col"] + 0.5) * 0.1, (best["row"] + 0.5) * 0.1])


def test_no_cluster_is_a_normal_empty_result(tmp_path, cli):
    path = make_map(tmp_path)
    code, out, err = cli("localize", path, "--goal", "toilet", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["found"] is False and doc["candidates"] == []
    code, _, err = cli("localize", path, "--goal", "toilet")
    assert code == 0 and "no valid" in err


@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--goal", "unicorn"], "not a category"),
        (["--goal", "bed", "--weights", "0.5,0.4"], "--weights"),
        (["--goal", "bed", "--weights", "a,b,c"], "--weights"),
        (["--goal", "bed", "--from", "3"], "--from"),
        (["--goal", "bed", "--from", "500,500"], "outside"),
        (["--goal", "bed", "--palette", "nosuchpalette"], "palette"),
    ],
)
def test_bad_inputs_exit_1_with_one_clear_line(tmp_path, cli, extra, needle):
    path = make_map(tmp_path)
    code, _, err = cli("localize", path, *extra)
    assert code == 1
    assert needle in err


def test_missing_file_and_wrong_palette_exit_1(tmp_path, cli):
    code, _, err = cli("localize", tmp_path / "nope.png", "--goal", "bed")
    assert code == 1 and "nope.png" in err
    path = make_map(tmp_path, "plmd")
    code, _, err = cli("localize", path, "--goal", "bed", "--palette", "semexp")
    assert code == 1 and "palette" in err
