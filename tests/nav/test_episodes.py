"""Episode files: habitat's format both ways, bad files as one sentence, shards, generation."""

import gzip
import json
import math

import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.nav.episodes import (
    Episode,
    GoalCamera,
    load_episodes,
    save_episodes,
    shard,
)
from plmd_cli.world.habitat_adapter import habitat_rotation, plmd_orientation
from plmd_cli.world.types import Pose


def _eps(task):
    starts = (Pose(1.25, -2.5, 0.3), Pose(3.0, 4.0, -2.0)) if task == "mron" else (Pose(1.25, -2.5, 0.3),)
    cam = GoalCamera(2.0, 1.0, 1.2, -math.pi / 6) if task == "iin" else None
    return [Episode(str(i), "house-005000", task, "tv_monitor", starts, 4.5 + i, 7 if task == "iin" else None,
                    0 if task == "iin" else None, cam, {"euclidean_distance": 3.0}) for i in range(3)]


@pytest.mark.parametrize("task", ["on", "iin", "mron"])
def test_episode_files_round_trip_in_habitat_fields(tmp_path, task):
    eps = _eps(task)
    goals = {"house-005000_7": {"object_id": "7", "object_category": "tv_monitor", "position": [2, 0, -1],
                                "image_goals": [{"position": [2.0, 0.88, -1.0], "rotation": habitat_rotation(1.2, -math.pi / 6),
                                                 "hfov": 79.0, "image_dimensions": [120, 160]}]}} if task == "iin" else {}
    path = save_episodes(tmp_path / "e.json.gz", eps, task, goals)
    doc = json.loads(gzip.decompress(path.read_bytes()))
    first = doc["episodes"][0]
    # habitat builds its episode classes from these dicts: only its own field names at the top
    allowed = {"episode_id", "scene_id", "start_position", "start_rotation", "info", "goals", "start_room",
               "shortest_paths", "object_category", "goal_object_id", "goal_image_id"}
    assert set(first) <= allowed and first["info"]["geodesic_distance"] == 4.5
    assert first["start_position"] == [1.25, 0.0, 2.5]  # plmd (x, y) -> habitat (x, up, -y)
    back = load_episodes(path, task)
    for a, b in zip(eps, back):
        assert (a.episode_id, a.scene_id, a.object_category, a.goal_object_id) == (b.episode_id, b.scene_id, b.object_category, b.goal_object_id)
        for p, q in zip(a.starts, b.starts):
            assert (q.x, q.y) == pytest.approx((p.x, p.y)) and math.remainder(q.heading - p.heading, 2 * math.pi) == pytest.approx(0, abs=1e-6)
    if task == "iin":
        assert back[0].goal_camera.elevation == pytest.approx(-math.pi / 6, abs=1e-6)
    assert path.read_bytes() == save_episodes(tmp_path / "f.json.gz", eps, task, goals).read_bytes()  # same bytes


def test_habitat_quaternions_invert():
    for heading in (-3.1, -1.0, 0.0, 0.7, 2.9):
        for elevation in (0.0, 0.5, -0.5):
            h, e = plmd_orientation(habitat_rotation(heading, elevation))
            assert math.remainder(h - heading, 2 * math.pi) == pytest.approx(0, abs=1e-9) and e == pytest.approx(elevation)


def _write(path, doc, gz=True):
    data = json.dumps(doc).encode()
    path.write_bytes(gzip.compress(data) if gz else data)
    return path


GOOD = {"episode_id": "1", "scene_id": "house-005000", "start_position": [0, 0, 0], "start_rotation": [0, 0, 0, 1],
        "object_category": "chair", "info": {"geodesic_distance": 3.0}}


@pytest.mark.parametrize("content,needle", [
    (b"not json at all", "not (gzipped) JSON"),
    ({"episodes": []}, "holds no episodes"),
    ({"something": 1}, "no 'episodes' list"),
    ({"episodes": [{**GOOD, "start_position": [0, 0]}]}, "episode #0 is malformed"),
    ({"episodes": [{k: v for k, v in GOOD.items() if k != "object_category"}]}, "object_category"),
    ({"episodes": [GOOD, GOOD]}, "occurs twice"),
])
def test_bad_episode_files_are_one_sentence(tmp_path, content, needle):
    path = tmp_path / "bad.json.gz"
    path.write_bytes(gzip.compress(content)) if isinstance(content, bytes) else _write(path, content)
    with pytest.raises(PlmdError, match="episode file") as e:
        load_episodes(path, "on")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_a_file_for_another_task_is_refused(tmp_path):
    path = _write(tmp_path / "on.json", {"episodes": [GOOD]}, gz=False)  # plain JSON reads too
    assert len(load_episodes(path, "on")) == 1
    with pytest.raises(PlmdError, match="holds ON episodes, not IIN"):
        load_episodes(path, "iin")


@pytest.mark.parametrize("n_episodes", [1, 7, 10])
@pytest.mark.parametrize("count", [1, 2, 3, 4])
def test_shards_partition_the_episode_set_exactly(n_episodes, count):
    eps = [Episode(str(i), "s", "on", "chair", (Pose(0, 0, 0),)) for i in range(n_episodes)]
    parts = [shard(eps, i, count) for i in range(count)]
    ids = [e.episode_id for p in parts for e in p]
    assert sorted(ids, key=int) == [e.episode_id for e in eps] and len(ids) == len(set(ids))
    with pytest.raises(PlmdError, match="--shard"):
        shard(eps, count, count)


def test_generated_episodes_are_held_out_bounded_and_stable():
    from plmd_cli.nav.generate import EpisodeSpec, generate_episodes

    with pytest.raises(PlmdError, match="training houses"):
        EpisodeSpec(houses=(3, 5000))
    spec = EpisodeSpec(task="on", num_episodes=2, houses=(5000,), seed=1)
    eps, goals = generate_episodes(spec)
    again, _ = generate_episodes(EpisodeSpec(task="on", num_episodes=1, houses=(5000,), seed=1))
    assert eps[0] == again[0]  # the first N of a longer set are the N-episode set
    for ep in eps:
        assert ep.scene_id == "house-005000" and 1.0 <= ep.geodesic_distance <= 30.0
        assert ep.object_category in ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")
        assert f"house-005000_{ep.object_category}" in goals


def test_scene_ids_resolve_like_habitat_paths(tmp_path):
    from plmd_cli.nav.scenes import resolve_scene, scene_set_id

    (tmp_path / "TEEsavR23oF.glb").write_bytes(b"")
    (tmp_path / "home1.json").write_text("{}")
    (tmp_path / ".scenes-config.json").write_text("{}")
    assert resolve_scene("hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb", tmp_path) == str(tmp_path / "TEEsavR23oF.glb")
    assert resolve_scene("home1.json", tmp_path) == str(tmp_path / "home1.json")
    assert resolve_scene("house-005003", None) == "procedural:5003"
    with pytest.raises(PlmdError, match="has no scene file under --scene-dir"):
        resolve_scene("elsewhere/unknown.glb", tmp_path)
    with pytest.raises(PlmdError, match="pass --scene-dir"):
        resolve_scene("unknown.glb", None)
    assert scene_set_id(house_seeds=range(5000, 5020)) == "houses:5000-5019"
    assert scene_set_id(scene_ids=["house-005001", "house-005000"]) == "houses:5000-5001"


def test_the_large_set_starts_outside_every_goal_room():
    from plmd_cli.labelmap import load_palette

    palette = load_palette("plmd")
    from plmd_cli.nav.generate import episode_set, generate_episodes
    from plmd_cli.nav.scenes import load_scene_source, resolve_scene

    spec = episode_set("large", num_episodes=2, houses=(6000, 6001))
    episodes, _goals = generate_episodes(spec)
    assert spec.scene_set() == "houses:large:6000-6001"
    for ep in episodes:
        assert ep.scene_id.startswith("house-large-") and 10.0 <= ep.geodesic_distance <= 40.0
        scene = load_scene_source(resolve_scene(ep.scene_id, None))
        start = scene.room_map[scene.grid.world_to_cell(ep.starts[0].x, ep.starts[0].y)]
        k = palette.find_category(ep.object_category)
        goal_rooms = {i.room for i in scene.instances if i.category and palette.find_category(i.category) == k}
        assert goal_rooms
        assert start >= 0 and scene.room_names[start] not in goal_rooms
