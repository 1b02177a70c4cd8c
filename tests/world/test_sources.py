import json
import subprocess
import sys

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, load_palette
from plmd_cli.world import EmbeddedSimulator, load_scene, render
from plmd_cli.world.types import Pose, SensorSpec

from plmd_cli.world.topdown_layers import _pad_cells

from .worlds import CATS, box_room_map


def _write_topdown(tmp_path, **kw):
    """The box room as an .npz whose JSON layout says channel 0 is the floor itself (not eroded)."""
    onehot, grid = box_room_map(chair_at=(3.0, 2.0), **kw)
    path = tmp_path / "room.npz"
    layout = json.dumps({"name": "box", "metres_per_pixel": 0.05, "channels": ["navigable", *CATS]})
    np.savez(path, map=onehot.astype(np.uint8), origin=np.array([grid.origin_x, grid.origin_y]), resolution=0.05,
             layout=np.asarray(layout))
    return path


def test_topdown_map_scene_loads_renders_and_round_trips_labels(tmp_path):
    s = load_scene(_write_topdown(tmp_path))
    pal = load_palette("plmd")
    chair = [i for i in s.instances if i.category == "chair"]
    assert len(chair) == 1 and chair[0].height == pytest.approx(0.88)
    labels = s.topdown_labels(pal)
    r, c = s.grid.world_to_cell(3.0, 2.0)
    assert labels[r, c] == CATEGORY_BASE + pal.category_index("chair")
    r, c = s.grid.world_to_cell(1.0, 1.0)
    assert labels[r, c] == FREE
    r, c = s.grid.world_to_cell(4.05, 2.0)
    assert labels[r, c] == OBSTACLE  # the wall band around the footprint
    assert s.quality["pieces"] == 1 and s.quality["eroded_m"] == 0.0
    assert chair[0].view_points
    # the chair is in front of an agent at (1, 2) looking along +x
    sim = EmbeddedSimulator()
    obs = sim.reset(s, Pose(1.0, 2.0, 0.0))
    m = obs.instance == chair[0].id
    assert m.sum() > 50 and (obs.semantic[m] == 0).all()
    assert abs(np.median(obs.depth[m]) - (3.0 - 0.2 - 1.0)) < 0.1


def test_bare_npy_topdown_map(tmp_path):
    onehot, _ = box_room_map()
    path = tmp_path / "m.npy"
    np.save(path, onehot)
    s = load_scene(path)  # 16 channels: semexp16, origin (0, 0), 5 cm, padded for walls
    assert s.grid.origin_x == pytest.approx(-0.05 * _pad_cells(0.05)) and s.navigable.any()


def _room_meshes():
    import trimesh

    parts = {
        "floor": trimesh.creation.box([6, 6, 0.1], trimesh.transformations.translation_matrix([0, 0, -0.05])),
        "wall_east": trimesh.creation.box([0.2, 6, 2.5], trimesh.transformations.translation_matrix([3.1, 0, 1.25])),
        "chair_1": trimesh.creation.box([0.5, 0.5, 0.9], trimesh.transformations.translation_matrix([1.5, 0, 0.45])),
        "bed_1": trimesh.creation.box([1.4, 2.0, 0.6], trimesh.transformations.translation_matrix([-1.5, 1.5, 0.3])),
    }
    return parts


def test_glb_mesh_scene_with_named_geometries(tmp_path):
    import trimesh

    sc = trimesh.Scene()
    for name, m in _room_meshes().items():
        sc.add_geometry(m, node_name=name, geom_name=name)
    path = tmp_path / "flat.glb"
    sc.export(path)
    table = {"up_axis": "z", "instances": [{"id": 1, "category": "chair", "name": "chair_1"},
                                            {"id": 2, "category": "bed", "name": "bed_1"}]}
    (tmp_path / "flat.categories.json").write_text(json.dumps(table))
    s = load_scene(path)
    assert {i.category for i in s.instances} == {"chair", "bed"}
    rgb, depth, sem, inst = render(s, Pose(0.0, 0.0, 0.0), SensorSpec())
    m = inst == 1
    assert m.sum() > 50 and (sem[m] == s.categories.index("chair")).all()
    assert np.median(depth[m]) == pytest.approx(1.25, abs=0.05)  # chair front face at x = 1.25
    assert not s.is_navigable(1.5, 0.0) and s.is_navigable(0.0, -1.5)


def test_ply_mesh_scene_with_face_labels_and_y_up(tmp_path):
    import trimesh

    parts = _room_meshes()
    labels = {"chair_1": 1, "bed_1": 2}
    mesh = trimesh.util.concatenate(list(parts.values()))
    face_instance = np.concatenate([np.full(len(m.faces), labels.get(n, 0)) for n, m in parts.items()])
    # store y-up as habitat does: plmd (x, y, z) -> file (x, z, -y)
    v = mesh.vertices.copy()
    mesh.vertices = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    path = tmp_path / "scan.ply"
    mesh.export(path)
    table = {"up_axis": "y", "face_instance": face_instance.tolist(),
             "instances": [{"id": 1, "category": "chair"}, {"id": 2, "category": "bed"}]}
    (tmp_path / "scan.categories.json").write_text(json.dumps(table))
    s = load_scene(path)
    bed = next(i for i in s.instances if i.category == "bed")
    assert bed.center_xy == pytest.approx((-1.5, 1.5), abs=0.01) and bed.height == pytest.approx(0.6, abs=0.01)
    _, _, sem, inst = render(s, Pose(0.0, 0.0, 0.0), SensorSpec())
    assert (inst == 1).sum() > 50


@pytest.mark.parametrize(
    "name, content, needle",
    [
        ("bad.npy", b"not numpy", "not a readable"),
        ("flat.npy", None, "2-D"),
        ("bad.json", b"{\"format\": \"x\"}", "format"),
        ("bad.glb", b"garbage", "category table"),
        ("scene.fbx", b"x", "unknown type"),
    ],
)
def test_bad_scene_files_give_one_clear_error(tmp_path, name, content, needle):
    path = tmp_path / name
    if content is None:
        np.save(path, np.zeros((4, 4)))
    else:
        path.write_bytes(content)
    with pytest.raises(PlmdError) as e:
        load_scene(path)
    msg = str(e.value)
    assert needle in msg and str(path.name) in msg and "\n" not in msg


def test_corrupt_glb_with_table(tmp_path):
    (tmp_path / "x.glb").write_bytes(b"garbage")
    (tmp_path / "x.categories.json").write_text(json.dumps({"instances": []}))
    with pytest.raises(PlmdError, match="not a readable mesh"):
        load_scene(tmp_path / "x.glb")


def test_cli_bad_scene_exits_1_without_traceback(tmp_path):
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"nope")
    p = subprocess.run([sys.executable, "-m", "plmd_cli", "scenes", "show", str(bad), "--out", str(tmp_path / "o.png")],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and "bad.npy" in p.stderr


def test_label_map_png_round_trips_through_a_scene(tmp_path):
    """`plmd scenes show` output loads back as a scene whose true map matches the original's."""
    from plmd_cli.labelmap import write_label_map

    pal = load_palette("plmd")
    src = load_scene(_write_topdown(tmp_path))
    labels = src.topdown_labels(pal)
    png = tmp_path / "map.png"
    write_label_map(png, labels, pal)
    s = load_scene(png)
    back = s.topdown_labels(pal)
    # same grid spacing; origin (0, 0) + the wall margin => shift by the margin
    m = _pad_cells(0.05)
    inner = back[m : m + labels.shape[0], m : m + labels.shape[1]]
    cats = labels >= CATEGORY_BASE
    assert (inner[cats] == labels[cats]).mean() > 0.98
    assert (inner[labels == FREE] == FREE).mean() > 0.98
    assert any(i.category == "chair" for i in s.instances)


def test_habitat_adapter_without_habitat_sim_says_how_to_install():
    import importlib.util

    from plmd_cli.world.habitat_adapter import HabitatSimulator

    if importlib.util.find_spec("habitat_sim") is not None:
        pytest.skip("habitat-sim is installed")
    with pytest.raises(PlmdError, match="conda install habitat-sim"):
        HabitatSimulator()
