"""Top-down maps as scenes: the layer rules (speckle, eroded margin, walls, solid objects,
pieces, objects against walls), the quality report and its refusals, export, and the round trip
of issue 14."""

import json

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import CATEGORY_BASE, FREE, get_layout, load_palette, read_label_map
from plmd_cli.world import generate_house, load_scene, scene_from_house
from plmd_cli.world.topdown import export_layout, write_layout_file
from plmd_cli.world.topdown_layers import (
    FURNITURE_HEIGHT_M,
    OBJECT_GAP_HEIGHT_M,
    WALL_HEIGHT_M,
    layers_from_onehot,
    read_map_labels,
)

PLMD = load_palette("plmd")
RES = 0.05


def _semexp(h=90, w=110):
    return np.zeros((16, h, w), np.uint8)


def _save(path, arr):
    np.save(path, arr)
    return path


@pytest.fixture(scope="module")
def house():
    """A small procedural house (22.8 m2 navigable) and its semexp16 export."""
    src = scene_from_house(generate_house(1))
    arr, info = export_layout(src, "semexp16", speckle=0.05, seed=0)
    return src, arr, info


def test_speckle_is_closed_and_an_eroded_layer_is_not_eroded_again(tmp_path):
    m = _semexp()
    m[0, 20:60, 20:80] = 1  # the eroded navigable layer of one room
    holes = np.random.default_rng(0).random((40, 60)) < 0.05
    m[0, 20:60, 20:80][holes] = 0
    s = load_scene(_save(tmp_path / "room.npy", m))
    p = (s.grid.height - 90) // 2  # the wall margin added around the map
    nav = s.navigable[p:-p, p:-p]
    assert nav[20:60, 20:80].all() and nav.sum() == 40 * 60  # every hole closed, nothing eroded
    assert s.quality["speckle_filled_m2"] == round(holes.sum() * RES * RES, 2)
    assert s.quality["pieces"] == 1 and s.quality["navigable_m2"] == pytest.approx(2400 * RES * RES)
    floor = s.floor[p:-p, p:-p]
    # the floor is the layer dilated by round(0.18 / 0.05) = 4 cells: the eroded margin given back
    assert floor[16:64, 50].all() and not floor[15, 50] and not floor[64, 50]
    labels = s.topdown_labels(PLMD)[p:-p, p:-p]
    assert (labels[14:16, 50] == 2).all() and labels[13, 50] == 0  # a 0.1 m wall band, then outside


def test_walls_only_where_non_navigable_islands_are_furniture_objects_solid(tmp_path):
    m = _semexp()
    m[0, 20:60, 20:80] = 1
    m[0, 30:48, 40:58] = 0  # an 18-cell hole: a 10-cell piece of furniture widened by 2 x 4 cells
    m[10, 20:28, 70:80] = 1  # a refrigerator (tall) against the wall
    m[0, 16:32, 66:80] = 0  # ...and its eroded surroundings
    s = load_scene(_save(tmp_path / "room.npy", m))
    p = (s.grid.height - 90) // 2
    island = (slice(p + 35, p + 43), slice(p + 45, p + 53))
    assert not s.floor[island].any() and not s.navigable[island].any()
    layers_height = {ins.category: ins.height for ins in s.instances}
    assert layers_height == {"refrigerator": pytest.approx(1.84)}
    fridge = (slice(p + 20, p + 28), slice(p + 70, p + 80))
    assert not s.floor[fridge].any() and not s.navigable[fridge].any()  # no walkable floor inside it
    labels = s.topdown_labels(PLMD)
    assert (labels[fridge] == CATEGORY_BASE + PLMD.category_index("refrigerator")).all()
    # furniture of unknown kind stands 0.8 m tall, walls 2.5 m: check the mesh heights over each
    tops = {}
    for name, (r, c) in {"island": (p + 39, p + 49), "wall": (p + 15, p + 50)}.items():
        x, y = s.grid.cell_to_world(r, c)
        inside = (np.abs(s.triangles[:, :, 0].mean(1) - x) < 0.03) & (np.abs(s.triangles[:, :, 1].mean(1) - y) < 0.03)
        tops[name] = float(s.triangles[inside][:, :, 2].max())
    assert tops == {"island": pytest.approx(FURNITURE_HEIGHT_M), "wall": pytest.approx(WALL_HEIGHT_M)}


def test_every_piece_is_kept_and_episodes_start_in_the_largest(tmp_path):
    m = _semexp()
    m[0, 20:60, 10:50] = 1
    m[0, 20:40, 70:95] = 1
    s = load_scene(_save(tmp_path / "two.npy", m))
    assert s.quality["pieces"] == 2 and s.quality["piece_m2"] == [4.0, 1.25]
    assert s.quality["start_piece_m2"] == 4.0 and s.navigable.sum() == 1600 + 500
    rng = np.random.default_rng(0)
    for _ in range(30):
        pose = s.sample_start(rng)
        r, c = s.grid.world_to_cell(pose.x, pose.y)
        assert s.start_region[r, c]


def test_implausible_maps_are_refused_in_one_sentence(tmp_path):
    m = _semexp()
    m[4, 10:80, 10:100] = 1  # a 31 m2 bed and 0.1 m2 of floor: a layout mix-up
    m[0, 5:7, 5:7] = 1
    with pytest.raises(PlmdError) as e:
        load_scene(_save(tmp_path / "tiny.npy", m))
    msg = str(e.value)
    assert "tiny.npy" in msg and "navigable" in msg and "--layout" in msg and "\n" not in msg
    out = _semexp()
    out[0] = 1
    out[0, 20:60, 20:80] = 0  # channel 0 holds out-of-bounds: everything but the house
    with pytest.raises(PlmdError, match="out-of-bounds"):
        load_scene(_save(tmp_path / "inverted.npy", out))
    assert "map_quality" in read_map_labels(tmp_path / "inverted.npy", PLMD).to_dict()  # labels are not refused


def test_a_layout_without_a_cell_size_needs_one(tmp_path):
    m = _semexp()[:3]
    m[0, 20:60, 20:80] = 1
    spec = json.dumps({"name": "noscale", "navigable_eroded_m": 0.18, "channels": ["navigable", "wall", "sofa"]})
    np.savez(tmp_path / "m.npz", map=m, layout=np.asarray(spec))
    with pytest.raises(PlmdError) as e:
        load_scene(tmp_path / "m.npz")
    assert "no cell size" in str(e.value) and "--metres-per-pixel" in str(e.value)
    s = load_scene(tmp_path / "m.npz", metres_per_pixel=0.1)
    assert s.grid.metres_per_pixel == 0.1 and s.quality["navigable_m2"] == pytest.approx(2400 * 0.01)


def test_export_is_speckled_eroded_and_keeps_categories(house):
    src, arr, info = house
    assert arr.shape == (16, *src.grid.shape) and arr.dtype == np.uint8 and info["unexported"] == {}
    nav = arr[0] > 0
    clear = src.navigable  # the source's own erosion (largest piece) is inside the exported layer
    kept = nav[clear].mean()
    assert 0.93 < kept < 0.97  # 5 % speckle
    assert not (nav & ~src.floor).any()
    labels = src.topdown_labels(PLMD)
    bed = CATEGORY_BASE + PLMD.category_index("bed")
    assert ((arr[4] > 0) == (labels == bed)).all()


def test_round_trip_through_collect_scene_dir(house, tmp_path):
    """Issue 14, must show: an exported house re-imported through collect --scene-dir keeps its
    navigable area (within 10 %) and what the robot maps as free is truly free (>= 98 %)."""
    from plmd_cli.data.collect import CollectConfig, collect

    src, arr, _ = house
    folder = tmp_path / "maps"
    write_layout_file(folder / "house1.npz", arr, get_layout("semexp16", PLMD), src.grid)
    res = collect(CollectConfig(scene_dir=str(folder), steps=120, every=60, resolution=64, semantics="gt"),
                  tmp_path / "data")
    q = res["scene_quality"]["house1"]
    source_m2 = src.summary()["navigable_m2"]
    assert abs(q["navigable_m2"] / source_m2 - 1) < 0.10, (q, source_m2)
    imported = load_scene(folder / "house1.npz")
    final = read_label_map(tmp_path / "data" / "episodes" / "s0000_e00" / "final.png", PLMD)
    rr, cc = np.nonzero(final == FREE)
    assert len(rr) > 2000  # the episode mapped a real part of the house
    x, y = imported.grid.cell_to_world(rr, cc)
    r2, c2 = src.grid.world_to_cell(x, y)
    truly_free = (src.topdown_labels(PLMD)[r2, c2] == FREE).mean()
    assert truly_free >= 0.98, truly_free


def test_poni_wall_channel_round_trip(house, tmp_path):
    src, _, _ = house
    arr, _ = export_layout(src, "poni17", speckle=0.05, seed=1)
    s = load_scene(_save(tmp_path / "p.npy", arr))
    assert abs(s.quality["navigable_m2"] / src.summary()["navigable_m2"] - 1) < 0.10
    # walls stand where the wall channel says, and the floor given back is the source's free floor
    p = (s.grid.height - src.grid.height) // 2
    labels = s.topdown_labels(PLMD)[p:-p, p:-p]
    assert (labels == 2)[arr[1] > 0].mean() > 0.95
    assert (src.topdown_labels(PLMD)[labels == FREE] == FREE).mean() > 0.99


def test_label_grid_of_a_map_matches_its_scene(house, tmp_path):
    src, arr, _ = house
    m = read_map_labels(_save(tmp_path / "h.npy", arr), PLMD)
    assert m.layout == "semexp16" and m.metres_per_pixel == 0.05 and m.scale_source == "layout"
    assert m.labels.shape == src.grid.shape and m.unmapped == {}
    s = load_scene(tmp_path / "h.npy")
    p = (s.grid.height - src.grid.height) // 2
    scene_labels = s.topdown_labels(PLMD)[p:-p, p:-p]
    assert (scene_labels == m.labels).mean() > 0.97


def test_layers_of_a_small_grid_keep_their_spacing():
    nav = np.zeros((30, 30), bool)
    nav[8:22, 8:22] = True
    layers = layers_from_onehot(nav, np.zeros_like(nav), np.full(nav.shape, -1, np.int16), [],
                                GridSpec(30, 30, 0.1, 2.0, 3.0), eroded_m=0.2, check=False)
    assert layers.grid.metres_per_pixel == 0.1 and layers.grid.origin_x == pytest.approx(2.0 - 0.1 * layers.pad)
    assert layers.quality["eroded_m"] == 0.2


# ---- issue 31, part 3: objects against walls -------------------------------------------------


def _tv_against_the_outer_wall(tmp_path, wall_rows=None):
    """A 3 x 2 m room (semexp16, or poni17 with `wall_rows` marked wall right across it) and a
    1 m tv, 2 cells deep, against its outer wall 0.3 m from the navigable layer (rows 14-19 are
    unlabelled: the eroded margin gives back 4, 2 are left): a tv on its stand as SemExp maps it."""
    from plmd_cli.nav.scenes import load_scene_source, resolve_scene

    m = np.zeros((16 if wall_rows is None else 17, 90, 110), np.uint8)
    m[0, 20:60, 20:80] = 1
    tv = 1 + (wall_rows is not None) + 5  # channel of SemExp's sixth category
    m[tv, 12:14, 45:65] = 1
    if wall_rows is not None:
        m[1, wall_rows, 10:100] = 1
    (tmp_path / "maps").mkdir()
    np.save(tmp_path / "maps" / "tvroom.npy", m)
    # the way `plmd navigate --scene-dir maps/` builds an episode's scene
    return load_scene_source(resolve_scene("tvroom", tmp_path / "maps"))


def _top(s, r, c):
    """The mesh's highest point over cell (r, c) of the map (the scene pads the map)."""
    p = (s.grid.height - 90) // 2
    x, y = s.grid.cell_to_world(r + p, c + p)
    inside = (np.abs(s.triangles[:, :, 0].mean(1) - x) < 0.03) & (np.abs(s.triangles[:, :, 1].mean(1) - y) < 0.03)
    return float(s.triangles[inside][:, :, 2].max())


def test_an_object_short_of_the_floor_against_a_wall_is_seen_and_its_episode_runs(tmp_path):
    """Issue 31: the unlabelled cells between the floor and a tv against the wall used to join the
    wall band (2.5 m): the tv had no view points and every episode with goal tv was refused."""
    from plmd_cli.nav.config import NavConfig
    from plmd_cli.nav.episode import run_episode
    from plmd_cli.nav.goals import resolve_goal
    from tests.nav.worlds import episode

    s = _tv_against_the_outer_wall(tmp_path)
    (tv,) = [i for i in s.instances if i.category == "tv"]
    assert len(tv.view_points) > 20
    assert _top(s, 15, 55) == pytest.approx(OBJECT_GAP_HEIGHT_M)  # low furniture in front of the tv
    assert _top(s, 10, 55) == pytest.approx(WALL_HEIGHT_M)  # the wall behind it stands
    assert _top(s, 15, 25) == pytest.approx(WALL_HEIGHT_M)  # and the wall band away from it
    assert not s.navigable[s.grid.world_to_cell(2.75, 0.75)]  # the gap is not walkable
    assert 0 < s.quality["object_gap_m2"] < 0.2
    ep = episode(category="tv", starts=((2.5, 2.0, 0.0),), scene_id="tvroom")
    assert len(resolve_goal(ep, s, PLMD).view_points) == len(tv.view_points)
    rec = run_episode(ep, NavConfig(semantics="gt", max_steps=10), scene_dir=str(tmp_path / "maps"))
    assert "skipped" not in rec, rec  # served, not recorded as unservable
    assert rec["object_category"] == "tv" and rec["steps"] <= 10 and np.isfinite(rec["geodesic_distance"])


def test_a_wall_the_map_draws_between_floor_and_object_stays_structure(tmp_path):
    from plmd_cli.nav.goals import resolve_goal
    from tests.nav.worlds import episode

    s = _tv_against_the_outer_wall(tmp_path, wall_rows=slice(14, 16))
    assert _top(s, 15, 55) == pytest.approx(WALL_HEIGHT_M) and _top(s, 14, 50) == pytest.approx(WALL_HEIGHT_M)
    (tv,) = [i for i in s.instances if i.category == "tv"]
    assert tv.view_points == []
    with pytest.raises(PlmdError, match="seen from navigable floor"):
        resolve_goal(episode(category="tv", scene_id="tvroom"), s, PLMD)


def test_an_unlabelled_wall_between_two_floors_is_not_opened(tmp_path):
    """semexp16 draws no walls: a tv inside the 0.2 m wall between two rooms, one cell from each
    floor, must not make a window in it (the wall lies inside the footprint the floors close)."""
    m = np.zeros((16, 90, 110), np.uint8)
    m[0, 20:38, 20:80] = 1  # floor rows 16-41 once the margin is given back
    m[0, 50:70, 20:80] = 1  # floor rows 46-73: rows 42-45 are the wall
    m[6, 43:45, 45:65] = 1
    s = load_scene(_save(tmp_path / "two.npy", m))
    assert _top(s, 42, 55) == pytest.approx(WALL_HEIGHT_M) and _top(s, 45, 55) == pytest.approx(WALL_HEIGHT_M)
    assert s.quality["object_gap_m2"] == 0
    assert [i.view_points for i in s.instances if i.category == "tv"] == [[]]
