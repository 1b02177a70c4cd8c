"""One episode, start to record: the scene, the goal, K robots in lockstep, the measures.

ON and IIN have one robot; MRON has one per start, each with its own simulator, map, planner and
PLMD assist. Time steps run t = 1..max_steps; in each, every robot acts once. The episode ends
when a robot STOPs (for all robots, in MRON) or at max_steps. Measures for MRON: success if the
robot that stopped is at the goal; SPL's shortest path l is the shortest of all the robots'
(info.geodesic_distance) and p is the path of the deciding robot (the one that stopped, else the
one that ended nearest the goal); soft_spl and distance_to_goal are that robot's.

Every random choice comes from generators seeded with (seed, episode_id, robot), so an episode's
record does not depend on which worker runs it, on the shard, or on what ran before it; only the
timings (wall_s, plmd_s) vary between runs.

An episode its scene cannot serve (UnservableEpisode: no goal instance seen from navigable floor,
a category the palette lacks) comes back as {"episode_id", "scene_id", "skipped": reason}.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass, field

import numpy as np

from plmd_cli.labelmap import load_palette
from plmd_cli.nav.config import AssistConfig, NavConfig
from plmd_cli.nav.episodes import Episode
from plmd_cli.nav.goals import UnservableEpisode, resolve_goal
from plmd_cli.nav.metrics import path_length, soft_spl, spl
from plmd_cli.nav.robot import Robot
from plmd_cli.nav.scenes import load_scene_source, resolve_scene
from plmd_cli.world.types import Action


@dataclass
class Team:
    robots: list
    seed: int
    shared: dict = field(default_factory=dict)  # strategy state the robots share (mcoconav's coordinator)


def episode_seed(seed: int, episode_id: str) -> int:
    return int.from_bytes(hashlib.sha256(f"{seed}:{episode_id}".encode()).digest()[:4], "little")


def build_team(episode: Episode, scene, config: NavConfig, assist: AssistConfig | None, seed: int) -> Team:
    from plmd_cli.data.collect import category_map_for
    from plmd_cli.nav.assist import PlmdAssist
    from plmd_cli.nav.strategies import make_strategy
    from plmd_cli.world import EmbeddedSimulator, SegmentationNoise

    palette = load_palette(config.palette)
    base = episode_seed(seed, episode.episode_id)
    segmentation = SegmentationNoise() if config.semantics == "noisy" else None
    goal = resolve_goal(episode, scene, palette, segmentation, base)
    cmap = category_map_for(list(scene.categories), palette)
    robots = []
    for k, start in enumerate(episode.starts):
        rng = np.random.default_rng([base, k])
        sim = EmbeddedSimulator(segmentation=segmentation, seed=int(rng.integers(2**31)))
        robots.append(Robot(k, sim, scene, start, goal, config, palette, cmap, int(rng.integers(2**31))))
    team = Team(robots, base)
    for robot in robots:
        robot.strategy = make_strategy(config.strategy, robot, team)
        if assist is not None:
            robot.assist = PlmdAssist(assist, robot, seed=(base % 1_000_000) * 16 + robot.index)
            if assist.goal != "candidate":
                robot.strategy.attach_belief(robot, robot.assist)
    return team


def run_episode(episode: Episode, config: NavConfig, assist: AssistConfig | None = None, seed: int = 0,
                scene_dir: str | None = None, video_dir: str | None = None, scene=None) -> dict:
    """Navigate one episode; returns its record (one JSONL line of the run). `scene`, if given,
    is used instead of resolving episode.scene_id."""
    t0 = time.perf_counter()
    if scene is None:
        scene = load_scene_source(resolve_scene(episode.scene_id, scene_dir))
    try:
        team = build_team(episode, scene, config, assist, seed)
    except UnservableEpisode as e:  # the runner records it as skipped, with the reason
        return {"episode_id": episode.episode_id, "scene_id": episode.scene_id, "skipped": str(e)}
    robots = team.robots
    for r in robots:
        r.reset()
    recorder = None
    if video_dir is not None:
        from plmd_cli.nav.video import VideoRecorder

        title = f"episode {episode.episode_id} {episode.task.upper()} {config.strategy}{' + PLMD' if assist else ''}: " \
                f"{episode.object_category}"
        recorder = VideoRecorder(video_dir, episode.episode_id, robots, title)
        recorder.capture(0)
    stopper = None
    t = 0
    for t in range(1, config.max_steps + 1):
        for r in robots:
            action = r.act(t)
            r.step(action)
            if action == Action.STOP:
                stopper = r
                break
        if recorder is not None and (t % config.video_every == 0 or stopper is not None):
            recorder.capture(t, "STOP" if stopper is not None else "")
        if stopper is not None:
            break
    record = measure(episode, team, stopper, t, config, assist is not None)
    if recorder is not None:
        record["video"] = recorder.finish()
    record["wall_s"] = round(time.perf_counter() - t0, 4)
    return record


def measure(episode: Episode, team: Team, stopper, t: int, config: NavConfig, plmd: bool) -> dict:
    """The episode's record from where the robots are now (see the module docstring)."""
    robots = team.robots
    goal_xy = robots[0].goal.view_points
    start_d = [r.sim.geodesic_distance((r.start.x, r.start.y), goal_xy) for r in robots]
    end_d = [r.sim.geodesic_distance((r.obs.true_pose.x, r.obs.true_pose.y), goal_xy) for r in robots]
    decider = stopper if stopper is not None else robots[int(np.argmin(end_d))]
    i = decider.index
    walked = path_length(decider.positions)
    success = stopper is not None and end_d[i] <= config.success_distance_m
    shortest = min(start_d)
    record = {
        "episode_id": episode.episode_id, "scene_id": episode.scene_id, "task": episode.task,
        "strategy": config.strategy, "plmd": plmd, "object_category": episode.object_category,
        "success": bool(success), "spl": round(spl(success, shortest, walked), 6),
        "soft_spl": round(soft_spl(start_d[i], end_d[i], walked), 6),
        "distance_to_goal": _finite(end_d[i]), "geodesic_distance": _finite(shortest),
        "path_length": round(walked, 4), "steps": t if len(robots) > 1 else decider.steps,
        "stopped": stopper is not None,
        "outcome": "success" if success else ("stopped_away" if stopper is not None else "timeout"),
        "robots": len(robots), "deciding_robot": i,
    }
    record["steps_by_kind"] = decider.steps_by_kind
    if len(robots) > 1:
        record["distances_to_goal"] = [_finite(d) for d in end_d]
    assists = [r.assist.record() for r in robots if r.assist is not None]
    record["plmd_s"] = round(sum(a["plmd_s"] for a in assists), 4)
    for key in ("plmd_calls", "plmd_skipped", "plmd_candidates"):
        record[key] = int(sum(a[key] for a in assists))
    strategy = robots[0].strategy
    if hasattr(strategy, "best_inliers"):
        record["iin_best_inliers"] = int(max(r.strategy.best_inliers for r in robots))
    return record


def _finite(v: float) -> float | None:
    return round(float(v), 4) if math.isfinite(v) else None
