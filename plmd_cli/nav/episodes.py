"""Navigation episodes in habitat-lab's dataset format (`.json.gz`), read and written.

ObjectNav (habitat-lab ObjectNavDatasetV1): every episode has episode_id, scene_id,
start_position [x, y_up, z] and start_rotation [x, y, z, w] in habitat's frame (converted with
plmd_cli.world.habitat_adapter), object_category and info.geodesic_distance.
Instance-ImageNav (InstanceImageNavDatasetV1) adds goal_object_id and goal_image_id; the file's
top-level `goals[<scene>_<object id>].image_goals[goal_image_id]` holds the goal camera
(position, rotation, hfov, image_dimensions), from which the goal image is rendered.
Multi-robot ObjectNav has no habitat format: it is an ObjectNav file whose episodes carry the K
starts in info.start_positions / info.start_rotations (start_position is robot 0's), so habitat
tools still read it. Episode dictionaries hold habitat's field names only (habitat builds its
episode classes from them and rejects unknown keys); plmd's extras live in `info` and in a
top-level "plmd" block.

Goals are not read from the file: they are the scene's instances of object_category (ON, MRON)
or the instance goal_object_id (IIN), with the view points the scene computes.
"""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from plmd_cli.core.errors import PlmdError
from plmd_cli.core.io import atomic_write_bytes
from plmd_cli.world.habitat_adapter import (
    habitat_position,
    habitat_rotation,
    plmd_heading,
    plmd_orientation,
    plmd_xy,
)
from plmd_cli.world.types import Pose, SensorSpec

EPISODES_FORMAT = "plmd-episodes"


@dataclass(frozen=True)
class GoalCamera:
    """Where an IIN goal image was taken from (plmd frame) and its image size."""

    x: float
    y: float
    heading: float
    elevation: float = 0.0
    hfov_deg: float = 79.0
    width: int = 160
    height: int = 120

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.heading, self.elevation)


@dataclass(frozen=True)
class Episode:
    episode_id: str
    scene_id: str
    task: str  # on | iin | mron
    object_category: str  # as the file names it (HM3D names such as tv_monitor are fine)
    starts: tuple[Pose, ...]  # one per robot
    geodesic_distance: float | None = None  # info.geodesic_distance as recorded (m)
    goal_object_id: int | None = None  # IIN
    goal_image_id: int | None = None  # IIN
    goal_camera: GoalCamera | None = None  # IIN; None: rendered from the instance's view points
    info: dict = field(default_factory=dict, compare=False)

    @property
    def goal_key(self) -> str:
        return f"{Path(self.scene_id).name}_{self.goal_object_id}"


# ---- writing -----------------------------------------------------------------------------------


def _r(v: float, nd: int = 5) -> float:
    return round(float(v), nd)


def episode_to_habitat(ep: Episode) -> dict:
    p0 = ep.starts[0]
    info = dict(ep.info)
    if ep.geodesic_distance is not None:
        info["geodesic_distance"] = _r(ep.geodesic_distance, 4)
    if ep.task == "mron":
        info["start_positions"] = [[_r(v) for v in habitat_position(p.x, p.y)] for p in ep.starts]
        info["start_rotations"] = [[_r(v, 7) for v in habitat_rotation(p.heading)] for p in ep.starts]
    d = {
        "episode_id": ep.episode_id, "scene_id": ep.scene_id,
        "start_position": [_r(v) for v in habitat_position(p0.x, p0.y)],
        "start_rotation": [_r(v, 7) for v in habitat_rotation(p0.heading)],
        "info": info, "goals": [], "start_room": None, "shortest_paths": None,
        "object_category": ep.object_category,
    }
    if ep.task == "iin":
        d["goal_object_id"] = str(ep.goal_object_id)
        d["goal_image_id"] = int(ep.goal_image_id or 0)
    return d


def image_goal(cam: GoalCamera) -> dict:
    """habitat's InstanceImageParameters of a goal camera (the pitch is in the rotation)."""
    return {"position": [_r(v) for v in habitat_position(cam.x, cam.y, SensorSpec().camera_height_m)],
            "rotation": [_r(v, 7) for v in habitat_rotation(cam.heading, cam.elevation)],
            "hfov": cam.hfov_deg, "image_dimensions": [cam.height, cam.width],
            "frame_coverage": None, "object_coverage": None}


def object_goal(object_id: int, category: str, xy: tuple[float, float]) -> dict:
    """habitat's ObjectGoal for one instance (view points are the scene's, so none are listed)."""
    return {"object_id": str(object_id), "object_category": category,
            "position": [_r(v) for v in habitat_position(xy[0], xy[1])], "view_points": []}


def save_episodes(path: str | Path, episodes: list[Episode], task: str, goals: dict | None = None,
                  provenance: dict | None = None) -> Path:
    """Write a habitat-format episode file (gzipped when the name ends in .gz), atomically.

    `goals`: ON/MRON {"<scene>_<category>": [object_goal, ...]} (habitat's goals_by_category);
    IIN {"<scene>_<object id>": object_goal + "image_goals": [image_goal, ...]}."""
    doc: dict = {"episodes": [episode_to_habitat(e) for e in episodes]}
    if task in ("on", "mron"):
        cats = sorted({e.object_category for e in episodes})
        doc["category_to_task_category_id"] = {c: i for i, c in enumerate(cats)}
        doc["category_to_scene_annotation_category_id"] = {c: i for i, c in enumerate(cats)}
        doc["goals_by_category"] = goals or {}
    else:
        doc["goals"] = goals or {}
    doc["plmd"] = {"format": EPISODES_FORMAT, "format_version": 1, "task": task, **(provenance or {})}
    data = (json.dumps(doc, sort_keys=True) + "\n").encode()
    if str(path).endswith(".gz"):
        data = gzip.compress(data, mtime=0)  # mtime 0: the same episodes give the same bytes
    return atomic_write_bytes(path, data)


# ---- reading -----------------------------------------------------------------------------------


def _read_doc(path: Path) -> dict:
    if not path.is_file():
        raise PlmdError(f"episode file {path} does not exist; give a habitat .json.gz file or use --num-episodes N.")
    try:
        raw = path.read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        doc = json.loads(raw.decode("utf-8"))
    except (OSError, EOFError, gzip.BadGzipFile, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise PlmdError(f"episode file {path} is not (gzipped) JSON ({type(e).__name__}); give a habitat episode file.") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise PlmdError(f"episode file {path} has no 'episodes' list; it is not a habitat episode file.")
    if not doc["episodes"]:
        raise PlmdError(f"episode file {path} holds no episodes; generate some with --num-episodes N.")
    return doc


def _numbers(value, n: int, what: str) -> list[float]:
    if (not isinstance(value, (list, tuple)) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise ValueError(f"{what} must be a list of {n} finite numbers, got {value!r}")
    return [float(v) for v in value]


def _start(position, rotation, what: str) -> Pose:
    x, y = plmd_xy(_numbers(position, 3, f"{what}start_position"))
    return Pose(x, y, plmd_heading(_numbers(rotation, 4, f"{what}start_rotation")), 0.0)


def _goal_camera(doc: dict, key: str, image_id: int) -> GoalCamera | None:
    goal = (doc.get("goals") or {}).get(key)
    if not isinstance(goal, dict):
        return None
    images = goal.get("image_goals") or []
    if not 0 <= image_id < len(images) or not isinstance(images[image_id], dict):
        return None
    g = images[image_id]
    x, y = plmd_xy(_numbers(g.get("position"), 3, "image_goals position"))
    h, w = (int(v) for v in g.get("image_dimensions") or [120, 160])
    heading, elevation = plmd_orientation(_numbers(g.get("rotation"), 4, "image_goals rotation"))
    return GoalCamera(x, y, heading, elevation, float(g.get("hfov") or 79.0), w, h)


def file_task(doc: dict) -> str:
    """The task an episode file is for: its plmd block, else what its first episode carries."""
    task = (doc.get("plmd") or {}).get("task") if isinstance(doc.get("plmd"), dict) else None
    if task in ("on", "iin", "mron"):
        return task
    first = doc["episodes"][0] if isinstance(doc["episodes"][0], dict) else {}
    if "goal_image_id" in first:
        return "iin"
    if isinstance(first.get("info"), dict) and "start_positions" in first["info"]:
        return "mron"
    return "on"


def parse_episode(d: dict, doc: dict, task: str) -> Episode:
    if not isinstance(d, dict):
        raise ValueError("it is not a JSON object")
    for key in ("episode_id", "scene_id", "start_position", "start_rotation"):
        if key not in d:
            raise ValueError(f"it lacks '{key}'")
    if not isinstance(d["scene_id"], str) or not d["scene_id"]:
        raise ValueError("'scene_id' must be a non-empty string")
    category = d.get("object_category")
    if not isinstance(category, str) or not category:
        raise ValueError("it lacks 'object_category' (the goal category name)")
    info = d.get("info") if isinstance(d.get("info"), dict) else {}
    if task == "mron":
        positions, rotations = info.get("start_positions"), info.get("start_rotations")
        if not isinstance(positions, list) or not isinstance(rotations, list) or len(positions) != len(rotations) or not positions:
            raise ValueError("a multi-robot episode needs info.start_positions and info.start_rotations of equal length")
        starts = tuple(_start(p, r, f"robot {k} ") for k, (p, r) in enumerate(zip(positions, rotations)))
    else:
        starts = (_start(d["start_position"], d["start_rotation"], ""),)
    geo = info.get("geodesic_distance")
    geo = float(geo) if isinstance(geo, (int, float)) and not isinstance(geo, bool) else None
    goal_id = image_id = camera = None
    if task == "iin":
        if "goal_object_id" not in d or "goal_image_id" not in d:
            raise ValueError("an Instance-ImageNav episode needs 'goal_object_id' and 'goal_image_id'")
        try:
            goal_id, image_id = int(d["goal_object_id"]), int(d["goal_image_id"])
        except (TypeError, ValueError):
            raise ValueError("'goal_object_id' and 'goal_image_id' must be integers") from None
        camera = _goal_camera(doc, f"{Path(d['scene_id']).name}_{goal_id}", image_id)
    extra = {k: v for k, v in info.items() if k not in ("geodesic_distance", "start_positions", "start_rotations")}
    return Episode(str(d["episode_id"]), d["scene_id"], task, category, starts, geo, goal_id, image_id, camera, extra)


def load_episodes(path: str | Path, task: str | None = None) -> list[Episode]:
    """Episodes of a habitat-format file; `task` (if given) must be what the file is for."""
    path = Path(path)
    doc = _read_doc(path)
    kind = file_task(doc)
    if task is not None and task != kind:
        if not (task == "on" and kind == "mron"):
            raise PlmdError(f"episode file {path} holds {kind.upper()} episodes, not {task.upper()}; "
                            f"use --task {kind} or another file.")
        kind = "on"
    out, seen = [], set()
    for i, d in enumerate(doc["episodes"]):
        try:
            ep = parse_episode(d, doc, kind)
        except ValueError as e:
            raise PlmdError(f"episode file {path}: episode #{i} is malformed ({e}); fix or drop that episode.") from None
        if ep.episode_id in seen:
            raise PlmdError(f"episode file {path}: episode_id {ep.episode_id!r} occurs twice; episode ids must be unique.")
        seen.add(ep.episode_id)
        out.append(ep)
    return out


def shard(episodes: list[Episode], index: int, count: int) -> list[Episode]:
    """Shard `index` of `count` (0-based): every count-th episode, so shards partition the set."""
    if count < 1 or not 0 <= index < count:
        raise PlmdError(f"--shard must be I/N with 0 <= I < N (got {index}/{count}).")
    return episodes[index::count]
