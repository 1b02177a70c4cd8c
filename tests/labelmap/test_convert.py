import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    OBSTACLE,
    UNKNOWN,
    UnmatchedColorsError,
    labels_from_parts,
    labels_to_rgb,
    labels_to_tensor,
    load_palette,
    obstacle_rgb,
    observed_mask,
    read_label_map,
    read_map_tensor,
    remap_labels,
    rgb_to_labels,
    semantic_rgb,
    tensor_to_labels,
    write_label_map,
    write_map_tensor,
)
from tests.conftest import house_like_labels

PALETTES = ["plmd", "semexp", "mpcat40"]


@st.composite
def label_grids(draw, palette_name):
    n = load_palette(palette_name).n
    h = draw(st.integers(1, 24))
    w = draw(st.integers(1, 24))
    seed = draw(st.integers(0, 2**32 - 1))
    return np.random.default_rng(seed).integers(0, CATEGORY_BASE + n, size=(h, w)).astype(np.int16)


@pytest.mark.parametrize("name", PALETTES)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_grid_rgb_tensor_round_trips_are_exact(name, data):
    palette = load_palette(name)
    labels = data.draw(label_grids(name))
    assert np.array_equal(rgb_to_labels(labels_to_rgb(labels, palette), palette), labels)
    tensor = labels_to_tensor(labels, palette.n)
    assert tensor.shape == (palette.n + 4, *labels.shape)
    assert np.array_equal(tensor_to_labels(tensor), labels)
    assert np.array_equal(labels_from_parts(semantic_rgb(labels, palette), obstacle_rgb(labels, palette), palette), labels)


@pytest.mark.parametrize("name", PALETTES)
@settings(max_examples=10, deadline=None)
@given(data=st.data())
def test_tensor_png_tensor_through_files(name, data, tmp_path_factory):
    palette = load_palette(name)
    labels = data.draw(label_grids(name))
    tensor = labels_to_tensor(labels, palette.n)
    folder = tmp_path_factory.mktemp("rt")
    write_map_tensor(folder / "m.npz", tensor)
    loaded = read_map_tensor(folder / "m.npz", palette)
    write_label_map(folder / "m.png", tensor_to_labels(loaded), palette)
    back = labels_to_tensor(read_label_map(folder / "m.png", palette), palette.n)
    assert np.array_equal(back, tensor)


def test_tensor_channel_order_follows_the_paper():
    palette = load_palette("plmd")
    labels = np.array([[UNKNOWN, 1, OBSTACLE, CATEGORY_BASE + 3]], dtype=np.int16)
    t = labels_to_tensor(labels, palette.n)
    n = palette.n
    assert t[3, 0, 3] == 1 and t[:n, 0, :3].sum() == 0  # semantic channel of category 3 (bed)
    assert list(t[n, 0]) == [0, 0, 1, 1]  # occupancy: obstacles and objects
    assert list(t[n + 1, 0]) == [0, 1, 1, 1]  # explored
    assert t[n + 2 :].sum() == 0  # positions are not part of a label map
    assert list(observed_mask(labels)[0]) == [False, True, True, True]


def test_unknown_colours_are_reported_not_guessed():
    palette = load_palette("plmd")
    rgb = labels_to_rgb(house_like_labels(), palette)
    rgb[5, 7] = (10, 200, 90)
    with pytest.raises(UnmatchedColorsError) as err:
        rgb_to_labels(rgb, palette)
    assert err.value.count == 1 and err.value.examples[0][:2] == (5, 7)
    assert "row 5, col 7" in str(err.value)
    snapped = rgb_to_labels(rgb, palette, snap=True)
    assert snapped.shape == rgb.shape[:2]


def _jpeg(rgb, quality, subsampling):
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, "JPEG", quality=quality, subsampling=subsampling)
    buf.seek(0)
    return buf


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("quality", [80, 95])
def test_jpeg_maps_decode_exactly_with_the_default_palette(tmp_path, seed, quality):
    palette = load_palette("plmd")
    labels = house_like_labels(seed=seed)
    path = tmp_path / "map.jpg"
    path.write_bytes(_jpeg(labels_to_rgb(labels, palette), quality, 0).getvalue())
    assert np.array_equal(read_label_map(path, palette), labels)


def test_jpeg_with_chroma_subsampling_is_nearly_exact(tmp_path):
    palette = load_palette("plmd")
    labels = house_like_labels(seed=1)
    path = tmp_path / "map.jpg"
    path.write_bytes(_jpeg(labels_to_rgb(labels, palette), 90, 2).getvalue())
    decoded = read_label_map(path, palette)
    assert (decoded != labels).mean() < 0.005


def test_semexp_palette_is_fragile_under_jpeg():
    """Measured, not assumed: SemExp's pastel colours do not survive JPEG at quality 80."""
    palette = load_palette("semexp")
    labels = house_like_labels(seed=0)
    rgb = np.asarray(Image.open(_jpeg(labels_to_rgb(labels, palette), 80, 0)).convert("RGB"))
    decoded = rgb_to_labels(rgb, palette, snap=True)
    assert (decoded != labels).mean() > 0


@pytest.mark.parametrize("mode", ["RGBA", "P", "L", "I;16", "RGB16"])
def test_png_modes(tmp_path, mode):
    palette = load_palette("plmd")
    labels = house_like_labels(h=40, w=64)  # non-square
    rgb = labels_to_rgb(labels, palette)
    path = tmp_path / "m.png"
    if mode == "RGBA":
        rgba = np.dstack([rgb, np.full(labels.shape, 255, np.uint8)])
        rgba[0, 0, 3] = 0  # a transparent pixel reads as unknown
        Image.fromarray(rgba).save(path)
        expected = labels.copy()
        expected[0, 0] = UNKNOWN
    elif mode == "P":
        Image.fromarray(rgb).quantize(colors=len(palette.label_colors()), method=Image.Quantize.MAXCOVERAGE).save(path)
        expected = labels
    else:
        # Grey maps: only unknown, free and obstacle (the obstacle visual map of a grey palette).
        grey_labels = np.where(labels >= CATEGORY_BASE, OBSTACLE, labels).astype(np.int16)
        grey = labels_to_rgb(grey_labels, palette)[..., 0]
        if mode == "L":
            Image.fromarray(grey).save(path)
        elif mode == "I;16":
            Image.fromarray(grey.astype(np.uint16) * 257).save(path)
        else:
            import cv2

            cv2.imwrite(str(path), np.dstack([grey] * 3).astype(np.uint16) * 257)
        expected = grey_labels
    assert np.array_equal(read_label_map(path, palette), expected)


def test_remap_between_palettes_by_name_and_alias():
    plmd, mp = load_palette("plmd"), load_palette("mpcat40")
    labels = np.array([[CATEGORY_BASE + plmd.category_index("couch"), CATEGORY_BASE + plmd.category_index("cup"), 1]], np.int16)
    out, dropped = remap_labels(labels, plmd, mp)
    assert mp.categories[out[0, 0] - CATEGORY_BASE] == "sofa"
    assert mp.categories[out[0, 1] - CATEGORY_BASE] == "objects"
    back, dropped_back = remap_labels(out, mp, plmd)
    assert back[0, 0] == labels[0, 0]
    assert back[0, 1] == OBSTACLE and dropped_back == {"objects": 1}  # no unique SemExp category


def test_bad_inputs(tmp_path):
    palette = load_palette("plmd")
    with pytest.raises(PlmdError, match="does not exist"):
        read_label_map(tmp_path / "missing.png", palette)
    (tmp_path / "text.png").write_text("hello")
    with pytest.raises(PlmdError, match="not an image"):
        read_label_map(tmp_path / "text.png", palette)
    np.save(tmp_path / "wrong.npy", np.zeros((7, 4, 4), np.float32))
    with pytest.raises(PlmdError, match="has 7 channels"):
        read_map_tensor(tmp_path / "wrong.npy", palette)
    with pytest.raises(PlmdError, match="out of range"):
        labels_to_rgb(np.array([[99]]), palette)
