"""The cheap explorer: 2-D ray-cast views along shortest paths of the true map (collect --explorer paths2d)."""

import json
import math

import numpy as np

from plmd_cli.data.collect import load_ref
from plmd_cli.data.paths2d import Paths2dConfig, path_views_episode, visible_cells
from plmd_cli.data.store import open_dataset
from plmd_cli.labelmap import UNKNOWN, load_palette
from tests.conftest import run_cli

MPP = 0.05
CFG = Paths2dConfig(hfov_deg=90.0, min_range_m=0.0, max_range_m=2.0)  # 40 cells


def test_a_wall_stops_the_view_after_its_face_and_nothing_behind_the_camera_is_seen():
    blocks = np.zeros((81, 81), bool)
    blocks[:, 60:63] = True  # a 3-cell wall, 20 cells ahead of the camera
    seen = visible_cells(blocks, (40, 40), 0.0, CFG, MPP)  # looking along +col
    assert seen[40, 45] and seen[40, 59] and seen[40, 60]  # the free cells and the wall's face
    assert not seen[40, 61:].any()  # the wall's inside and everything behind it
    assert not seen[40, :39].any()  # behind the camera
    assert not seen[5, 45]  # outside the 90 degree field of view (atan(35/5) > 45 degrees)
    assert seen[30, 50]  # inside it (45 degrees off the axis would be the edge)
    far = visible_cells(np.zeros((101, 101), bool), (50, 50), math.pi / 2, CFG, MPP)  # along +row
    assert far[89, 50] and not far[92, 50]  # 2 m = 40 cells of range
    near = visible_cells(np.zeros((101, 101), bool), (50, 50), 0.0, Paths2dConfig(min_range_m=0.5), MPP)
    assert not near[50, 55] and near[50, 62]  # the floor nearer than 0.5 m is below the camera's view


def test_an_episode_sees_only_true_labels_grows_over_time_and_is_seeded():
    pal = load_palette("plmd")
    scene = load_ref("procedural:1")
    truth = np.asarray(scene.topdown_labels(pal))
    snaps, final = path_views_episode(scene, truth, np.random.default_rng(3), 120, {20, 60, 120})
    assert set(snaps) == {20, 60, 120} and (snaps[120] == final).all()
    assert (snaps[20] <= snaps[60]).all() and (snaps[60] <= snaps[120]).all()
    assert snaps[20].sum() < snaps[120].sum()
    assert not (final & (truth == UNKNOWN)).any()  # outside the house is never seen
    assert final.sum() > 0.3 * (truth != UNKNOWN).sum()  # 120 steps see a good part of a small house
    again, _ = path_views_episode(scene, truth, np.random.default_rng(3), 120, {60})
    assert (again[60] == snaps[60]).all()


def test_collect_with_paths2d_writes_pairs_whose_inputs_are_the_true_map(tmp_path):
    out = tmp_path / "data"
    r = run_cli("collect", "--scenes", "2", "--steps", "60", "--every", "20", "--resolution", "32", "--seed", "1",
                "--explorer", "paths2d", "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    ds = open_dataset(out, verify=True)
    assert len(ds.records) > 0 and json.loads((out / "collect_config.json").read_text())["explorer"] == "paths2d"
    for rec in ds.records:
        pair = ds.load_pair(rec)
        seen = pair.input != UNKNOWN
        assert (pair.input[seen] == pair.truth[seen]).all()  # no mapping noise: labels are the truth
    bad = run_cli("collect", "--scenes", "1", "--explorer", "rays", "--out", tmp_path / "bad")
    assert bad.returncode == 1 and "--explorer" in bad.stderr and "Traceback" not in bad.stderr
