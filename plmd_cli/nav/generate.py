"""Episodes generated on held-out scenes (default: procedural houses 5000..5019, never trained on).

Two named episode sets (`--episode-set`, EPISODE_SETS): `small` (the default: houses 5000-5019 of
the default family, goals 1-30 m away) and `large` (40 houses 6000-6039 of the large family,
150-400 m2 with 8-16 rooms; goals 10-40 m away and never in the start room), where a plain
explorer misses many goals within 500 steps and a belief about the unseen has room to help.

Episode i uses scene i mod (number of scenes) and a generator seeded with (seed, i), so the same
settings give the same file, and the first N episodes of a longer file are the N-episode file.
Per episode: a goal category drawn among the HM3D goals the scene has (an instance that can be
seen from navigable floor); IIN also draws one instance and its goal camera
(plmd_cli.nav.goals.choose_goal_camera); then starts drawn on navigable cells whose geodesic
distance to the goal's view points lies in [min, max] m and from which no goal instance is in
view at any heading (12 renders, 30 degrees apart). MRON draws K such starts.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Callable

import numpy as np

from plmd_cli.core.errors import PlmdError
from plmd_cli.labelmap import load_palette
from plmd_cli.nav.config import HELD_OUT_HOUSES, HM3D_GOALS, TASKS, TRAINING_HOUSE_SEEDS
from plmd_cli.nav.episodes import Episode, image_goal, object_goal
from plmd_cli.nav.scenes import load_scene_source, scene_set_id
from plmd_cli.world.families import house_name
from plmd_cli.world.types import Pose, SensorSpec


@dataclass(frozen=True)
class EpisodeSpec:
    task: str = "on"
    num_episodes: int = 50
    seed: int = 0
    houses: tuple[int, ...] = HELD_OUT_HOUSES
    scene_dir: str | None = None  # generate on every scene file in this folder instead
    robots: int = 2  # MRON
    min_geodesic_m: float = 1.0
    max_geodesic_m: float = 30.0
    goals: tuple[str, ...] = HM3D_GOALS
    palette: str = "plmd"
    max_tries: int = 300  # start draws per episode before the scene is given up for it
    family: str = "default"  # procedural houses: the generator family (plmd_cli.world.families)
    exclude_start_room: bool = False  # no instance of the goal in the room the robot starts in

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise PlmdError(f"--task must be one of {', '.join(TASKS)} (got {self.task!r}).")
        if self.num_episodes < 1:
            raise PlmdError(f"--num-episodes must be at least 1 (got {self.num_episodes}).")
        if self.scene_dir is None:
            if not self.houses:
                raise PlmdError("the house list is empty; give at least one house seed.")
            leak = sorted(set(self.houses) & set(TRAINING_HOUSE_SEEDS))
            if leak:
                raise PlmdError(f"house seeds {leak[:5]} are among the model's training houses "
                                f"({TRAINING_HOUSE_SEEDS.start}..{TRAINING_HOUSE_SEEDS.stop - 1}); navigate on held-out "
                                "houses such as the default 5000..5019.")
        if self.robots < 1 or (self.task == "mron" and self.robots < 2):
            raise PlmdError(f"--robots must be at least 2 for MRON (got {self.robots}).")
        if not 0 <= self.min_geodesic_m < self.max_geodesic_m:
            raise PlmdError(f"geodesic bounds must satisfy 0 <= min < max (got {self.min_geodesic_m}, {self.max_geodesic_m}).")

    def scene_set(self) -> str:
        return scene_set_id(scene_dir=self.scene_dir) if self.scene_dir else \
            scene_set_id(house_seeds=self.houses, family=self.family)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["houses"] = list(self.houses) if self.scene_dir is None else None
        # Settings added after episode files were written, recorded only when set: a file generated
        # again with the same settings keeps its bytes (and its sha256, which pairs runs in reports).
        for key, default in LATE_FIELDS.items():
            if d[key] == default:
                del d[key]
        return d


LATE_FIELDS = {"family": "default", "exclude_start_room": False}


EPISODE_SETS: dict[str, dict] = {
    "small": {},
    "large": {"family": "large", "houses": tuple(range(6000, 6040)), "min_geodesic_m": 10.0, "max_geodesic_m": 40.0,
              "exclude_start_room": True},
}


def episode_set(name: str, **overrides) -> EpisodeSpec:
    """The EpisodeSpec of a named set, with `overrides` (task, num_episodes, seed, ...)."""
    if name not in EPISODE_SETS:
        raise PlmdError(f"--episode-set {name!r} is unknown; use one of {', '.join(EPISODE_SETS)}.")
    return EpisodeSpec(**(EPISODE_SETS[name] | overrides))


def _scenes(spec: EpisodeSpec) -> list[tuple[str, str]]:
    """[(scene_id, source)] in a fixed order."""
    if spec.scene_dir is None:
        from plmd_cli.world.families import procedural_source

        return [(house_name(s, spec.family), procedural_source(s, spec.family)) for s in spec.houses]
    from pathlib import Path

    from plmd_cli.nav.scenes import SCENE_SUFFIXES

    root = Path(spec.scene_dir)
    if not root.is_dir():
        raise PlmdError(f"--scene-dir {root} is not a folder; give a folder of scene files.")
    files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in SCENE_SUFFIXES
                   and not p.name.startswith(".") and not p.name.endswith(".categories.json"))
    if not files:
        raise PlmdError(f"--scene-dir {root} holds no scene files ({', '.join(SCENE_SUFFIXES)}).")
    return [(p.name, str(p)) for p in files]


def _goal_instances(scene, palette, name: str) -> list:
    k = palette.find_category(name)
    if k is None:
        return []
    return [i for i in scene.instances if i.category and palette.find_category(i.category) == k and i.view_points]


def _visible(scene, x: float, y: float, ids: set[int], sensor: SensorSpec) -> bool:
    from plmd_cli.world.embedded import render

    for k in range(12):
        inst = render(scene, Pose(x, y, k * math.pi / 6, 0.0), sensor)[3]
        if np.isin(inst, list(ids)).any():
            return True
    return False


def _goal_room_mask(scene, instances) -> np.ndarray | None:
    """Cells of the rooms that hold one of the instances (None: the scene has no rooms)."""
    if scene.room_map is None or not scene.room_names:
        return None
    rooms = {ins.room for ins in instances if ins.room}
    idx = [i for i, name in enumerate(scene.room_names) if name in rooms]
    return np.isin(scene.room_map, idx)


def _draw_start(scene, field: np.ndarray, ids: set[int], spec: EpisodeSpec, rng,
                banned: np.ndarray | None = None) -> tuple[Pose, float] | None:
    ok = scene.navigable & (field >= spec.min_geodesic_m) & (field <= spec.max_geodesic_m)
    if banned is not None:
        ok &= ~banned
    rows, cols = np.nonzero(ok)
    if rows.size == 0:
        return None
    sensor = SensorSpec()
    for _ in range(spec.max_tries):
        k = int(rng.integers(rows.size))
        x, y = scene.grid.cell_to_world(rows[k], cols[k])
        if not _visible(scene, x, y, ids, sensor):
            return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)), 0.0), float(field[rows[k], cols[k]])
    return None


def _episode(i: int, scene_id: str, scene, spec: EpisodeSpec, palette) -> tuple[Episode, str, dict] | None:
    rng = np.random.default_rng([spec.seed, i])
    names = [g for g in spec.goals if _goal_instances(scene, palette, g)]
    order = list(rng.permutation(len(names)))
    for j in order:
        name = names[j]
        instances = _goal_instances(scene, palette, name)
        camera = None
        if spec.task == "iin":
            from plmd_cli.nav.goals import choose_goal_camera

            ins = instances[int(rng.integers(len(instances)))]
            camera = choose_goal_camera(scene, ins.id, rng)
            instances = [ins]
        vps = [(p.x, p.y) for ins in instances for p in ins.view_points]
        field = scene.geodesic_field(vps)
        ids = {ins.id for ins in instances}
        banned = _goal_room_mask(scene, instances) if spec.exclude_start_room else None
        starts, dists = [], []
        for _robot in range(spec.robots if spec.task == "mron" else 1):
            drawn = _draw_start(scene, field, ids, spec, rng, banned)
            if drawn is None:
                break
            starts.append(drawn[0])
            dists.append(drawn[1])
        else:
            closest = min(instances, key=lambda ins: math.hypot(ins.center_xy[0] - starts[0].x, ins.center_xy[1] - starts[0].y))
            info = {"euclidean_distance": round(min(math.hypot(ins.center_xy[0] - starts[0].x, ins.center_xy[1] - starts[0].y)
                                                    for ins in instances), 4),
                    "closest_goal_object_id": str(closest.id)}
            if spec.task == "mron":
                info["geodesic_distances"] = [round(d, 4) for d in dists]
            ep = Episode(str(i), scene_id, spec.task, name, tuple(starts), min(dists),
                         instances[0].id if spec.task == "iin" else None, 0 if spec.task == "iin" else None, camera, info)
            if spec.task == "iin":
                goal = object_goal(instances[0].id, name, instances[0].center_xy) | {"image_goals": [image_goal(camera)]}
                return ep, ep.goal_key, goal
            return ep, f"{scene_id}_{name}", [object_goal(ins.id, name, ins.center_xy) for ins in instances]
    return None


def generate_episodes(spec: EpisodeSpec, progress: Callable[[int], None] | None = None) -> tuple[list[Episode], dict]:
    """(episodes, habitat goals block); see the module docstring."""
    palette = load_palette(spec.palette)
    scenes = _scenes(spec)
    by_scene: dict[int, list[int]] = {}
    for i in range(spec.num_episodes):
        by_scene.setdefault(i % len(scenes), []).append(i)
    made: dict[int, Episode] = {}
    goals: dict = {}
    for s, indices in sorted(by_scene.items()):  # one scene load per scene
        scene_id, source = scenes[s]
        scene = load_scene_source(source)
        for i in indices:
            out = _episode(i, scene_id, scene, spec, palette)
            if out is None:
                raise PlmdError(f"scene {scene_id} has no start {spec.min_geodesic_m}-{spec.max_geodesic_m} m from any "
                                f"of the goals {', '.join(spec.goals)} with the goal out of view; widen the geodesic "
                                "bounds or leave the scene out.")
            ep, key, goal = out
            if spec.task == "iin":  # several episodes may share an instance, each with its own goal camera
                entry = goals.setdefault(key, {**goal, "image_goals": []})
                entry["image_goals"] += goal["image_goals"]
                ep = replace(ep, goal_image_id=len(entry["image_goals"]) - 1)
            else:
                goals[key] = goal
            made[i] = ep
            if progress is not None:
                progress(1)
    return [made[i] for i in range(spec.num_episodes)], goals
