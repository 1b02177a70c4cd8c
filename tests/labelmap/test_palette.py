import json

import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import list_palettes, load_palette, palette_from_dict


def test_shipped_palettes_load_and_are_validated():
    assert {"plmd", "semexp", "mpcat40"} <= set(list_palettes())
    semexp = load_palette("semexp")
    assert semexp.n == 15
    # The exact SemExp colours: chair and bottle from the SemExp palette file.
    assert semexp.category_colors[0] == (239, 199, 168)
    assert semexp.category_colors[-1] == (239, 168, 190)
    assert semexp.reserved["obstacle"] == (153, 153, 153)
    assert load_palette("mpcat40").n == 38


def test_default_palette_is_well_separated_and_shares_semexp_categories():
    plmd, semexp = load_palette("plmd"), load_palette("semexp")
    assert plmd.categories == semexp.categories
    assert plmd.min_color_distance > 90
    assert semexp.min_color_distance < 20  # why the default palette exists


@pytest.mark.parametrize(
    "alias, canonical", [("sofa", "couch"), ("plant", "potted plant"), ("tv_monitor", "tv"), ("Potted_Plant", "potted plant")]
)
def test_aliases(alias, canonical):
    p = load_palette("plmd")
    assert p.category_index(alias) == p.categories.index(canonical)


def test_mpcat40_aliases_map_semexp_names():
    mp = load_palette("mpcat40")
    assert mp.categories[mp.category_index("couch")] == "sofa"
    assert mp.categories[mp.category_index("tv")] == "tv_monitor"


def test_unknown_category_is_a_clear_error():
    with pytest.raises(PlmdError, match="not a category"):
        load_palette("plmd").category_index("spaceship")


def _base():
    return {
        "name": "t",
        "reserved": {"unknown": [255, 255, 255], "free": [200, 200, 200], "obstacle": [60, 60, 60]},
        "categories": [{"name": "chair", "color": [255, 0, 0]}, {"name": "bed", "color": [0, 0, 255]}],
    }


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["categories"].append({"name": "cup", "color": [255, 0, 0]}), "same colour"),
        (lambda d: d["categories"].append({"name": "cup", "color": [252, 3, 0]}), "nearly the same"),
        (lambda d: d["categories"].append({"name": "cup", "color": [60, 60, 60]}), "reserved 'obstacle'"),
        (lambda d: d["reserved"].pop("free"), "'free' is missing"),
        (lambda d: d["reserved"].update(unknown=[0, 0, 0]), "must be white"),
        (lambda d: d["categories"].append({"name": "Chair", "color": [0, 255, 0]}), "listed twice"),
        (lambda d: d["categories"][0].update(color=[300, 0, 0]), "0-255"),
        (lambda d: d.update(aliases={"sofa": "couch"}), "not a category"),
    ],
)
def test_malformed_palettes_fail_with_one_clear_message(mutate, message):
    data = _base()
    mutate(data)
    with pytest.raises(PlmdError, match=message):
        palette_from_dict(data, "my.json")


def test_bad_palette_file_names_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("{not json")
    with pytest.raises(PlmdError, match="broken.json is not valid JSON"):
        load_palette(str(bad))
    good = tmp_path / "good.json"
    good.write_text(json.dumps(_base()))
    assert load_palette(str(good)).n == 2
    with pytest.raises(PlmdError, match="unknown palette"):
        load_palette("no-such-palette")


def test_sha256_ignores_formatting_but_not_content(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_base()))
    b.write_text(json.dumps(_base(), indent=4))
    assert load_palette(str(a)).sha256 == load_palette(str(b)).sha256
    changed = _base()
    changed["categories"][0]["color"] = [250, 40, 0]
    assert palette_from_dict(changed).sha256 != load_palette(str(a)).sha256
