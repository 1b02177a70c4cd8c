"""The GoalFollower (shared by collect's FBE and every navigation strategy) and the FBE split.

The two golden hashes were taken with the FrontierExplorer from before the split into
FrontierGoals + GoalFollower (commit 5925eb3): the split must not move the explorer by a
millimetre, nor change one byte that `plmd collect` writes. If the world, the mapper or the
explorer's behaviour is changed on purpose, rerun this file's `_trajectory` and `_collect_tree`
and update the constants in the same commit, saying why.
"""

import hashlib
import json

import numpy as np

from plmd_cli.core.grid import GridSpec
from plmd_cli.mapping.follow import FollowConfig, GoalFollower
from plmd_cli.world.types import Action, Pose

TRAJECTORY_SHA256 = "ed1f3dfaf220c8cf7e052e09054ccac2c365bfc70b59e003bf770c9ec4376058"  # house 1, 150 FBE steps
FINAL_LABELS_SHA256 = "0cf809995cfa192a8d9a96e8fc32d402bf6ffd57991a24780448672868bb562b"
COLLECT_TREE_SHA256 = "80d89e43db37c926aa7c93a8d2e694baa82645f57677313fe2953852eee5f23d"  # 1 house, 40 steps


def _trajectory():
    from plmd_cli import world
    from plmd_cli.data.collect import CollectConfig, explore_episode

    cfg = CollectConfig(scenes=1, seed=1, steps=150, every=50, resolution=32)
    scene = world.scene_from_house(world.generate_house(1))
    poses = []

    def on_step(t, m, obs):
        p = obs.true_pose
        poses.append((round(p.x, 6), round(p.y, 6), round(p.heading, 6)))

    mapper, _snaps, _start = explore_episode(cfg, scene, [1, 0, 0], set(), on_step)
    return hashlib.sha256(json.dumps(poses).encode()).hexdigest(), hashlib.sha256(mapper.labels().tobytes()).hexdigest()


def _collect_tree(out):
    from plmd_cli.data.collect import CollectConfig, collect

    collect(CollectConfig(scenes=1, seed=1, steps=40, every=20, resolution=32), out)
    tree = {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.rglob("*")) if p.is_file()}
    return hashlib.sha256(json.dumps(tree, sort_keys=True).encode()).hexdigest()


def test_explorer_walks_exactly_as_before_the_split():
    assert _trajectory() == (TRAJECTORY_SHA256, FINAL_LABELS_SHA256)


def test_collect_writes_the_same_bytes_as_before_the_split(tmp_path):
    assert _collect_tree(tmp_path / "ds") == COLLECT_TREE_SHA256


GRID = GridSpec(60, 60, 0.05, 0.0, 0.0)


def _open_plan(follower, pose):
    known = np.zeros(GRID.shape, bool)
    known[5:55, 5:55] = True
    return follower.plan(pose, np.zeros(GRID.shape, bool), known)


def test_follower_walks_to_an_area_and_reports_reaching_it():
    f = GoalFollower(GRID, seed=0)
    pose = Pose(0.5, 1.5, 0.0)  # cell (30, 10), facing +x
    plan = _open_plan(f, pose)
    goal = plan.area_goal(np.array([[30, 50]]), radius_cells=4)
    action, reached = f.towards(plan, goal)
    assert action == Action.MOVE_FORWARD and not reached
    near = plan.area_goal(np.array([[30, 11]]), radius_cells=4)
    assert f.towards(plan, near) == (None, True)
    assert plan.area_goal(np.array([[500, 500]]), 4) is None  # outside the window


def test_follower_reports_an_unreachable_goal():
    f = GoalFollower(GRID, seed=0)
    obstacle = np.zeros(GRID.shape, bool)
    obstacle[:, 30] = True  # a wall from top to bottom
    known = np.ones(GRID.shape, bool)
    plan = f.plan(Pose(0.5, 1.5, 0.0), obstacle, known)
    assert f.towards(plan, plan.cell_goal((30, 50))) == (None, False)


def test_three_bumps_start_a_seeded_turn_away():
    from plmd_cli.world.types import Observation
    from tests.mapping.test_explore import GRID as G

    f = GoalFollower(G, config=FollowConfig(bumps_before_recovery=2), seed=3)
    obs = Observation(np.zeros((1, 1, 3), np.uint8), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)),
                      Pose(0, 0, 0), Pose(0, 0, 0), collided=True)
    f.remember(Action.MOVE_FORWARD)
    assert f.recover(obs) == (None, False)
    f.remember(Action.MOVE_FORWARD)
    action, stuck = f.recover(obs)
    assert stuck and action in (Action.TURN_LEFT, Action.TURN_RIGHT)
    assert f.blocked.any()
