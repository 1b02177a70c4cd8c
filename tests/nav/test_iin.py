"""Instance-ImageNav: the goal-image matcher tells instances of one category apart, and the iin
strategy finds the pictured chair, not its twin."""

import math

import pytest

from plmd_cli.labelmap import load_palette
from plmd_cli.nav.config import IinConfig, NavConfig
from plmd_cli.nav.episode import run_episode
from plmd_cli.nav.goals import resolve_goal
from plmd_cli.nav.matching import GoalMatcher
from plmd_cli.world.embedded import render
from plmd_cli.world.types import Pose
from tests.nav.worlds import episode, room_scene


@pytest.fixture(scope="module")
def twins():
    # two chairs in one room, each with its own texture; the goal is chair 2
    return room_scene(width=6.0, depth=4.0, objects=(("chair", 1.0, 3.2), ("chair", 5.0, 3.2)))


def test_the_matcher_confirms_the_pictured_chair_only(twins):
    goal = resolve_goal(episode(task="iin", goal_object_id=2), twins, load_palette("plmd"))
    assert goal.image is not None and goal.image_mask.mean() > 0.05
    matcher = GoalMatcher(goal.image, goal.image_mask, IinConfig())
    cam = goal.camera.pose

    def score(pose, instance):
        rgb, depth, _sem, inst = render(twins, pose)
        return matcher.match(rgb, (inst == instance) & (depth > 0)).inliers

    same = score(Pose(cam.x, cam.y, cam.heading + 0.15, cam.elevation), 2)
    # the twin, seen from the mirrored position
    twin = score(Pose(6.0 - cam.x, cam.y, math.pi - cam.heading, cam.elevation), 1)
    cfg = IinConfig()
    assert same >= cfg.strong_inliers > cfg.medium_inliers > twin


def test_iin_goes_to_the_pictured_chair(twins):
    ep = episode(task="iin", goal_object_id=2, starts=((3.0, 1.0, math.pi / 2),))
    rec = run_episode(ep, NavConfig(task="iin", strategy="iin", semantics="gt", max_steps=200), scene=twins)
    assert rec["success"] and rec["iin_best_inliers"] >= IinConfig().strong_inliers
    assert rec["distance_to_goal"] <= 0.2
