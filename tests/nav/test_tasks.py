"""Episodes end to end in tiny real scenes: fbe finds the goal, a STOP far from it fails, the
second robot of a team can be the one that succeeds, the oracle walks near the shortest path."""

import math

import pytest

from plmd_cli.nav.config import NavConfig
from plmd_cli.nav.episode import build_team, measure, run_episode
from plmd_cli.world.types import Action
from tests.nav.worlds import episode, room_scene

GT = dict(semantics="gt", max_steps=150)


@pytest.fixture(scope="module")
def split_room():
    # the chair is behind a wall with a door: the robot must explore to find it
    return room_scene(width=6.0, depth=4.0, objects=(("chair", 5.0, 3.2),), split_at=3.0, door=(0.2, 1.4))


def test_fbe_finds_the_goal_behind_a_wall(split_room):
    ep = episode(starts=((1.0, 3.0, math.pi),))  # facing away from the door
    rec = run_episode(ep, NavConfig(strategy="fbe", **GT), scene=split_room)
    assert rec["success"] and rec["outcome"] == "success" and rec["stopped"]
    assert rec["distance_to_goal"] <= 0.2
    assert 0 < rec["spl"] <= 1 and rec["spl"] == pytest.approx(min(1.0, rec["geodesic_distance"] / rec["path_length"]), abs=1e-3)
    assert rec["steps"] < 150 and rec["steps_by_kind"]["explore"] > 0 and rec["steps_by_kind"]["goal"] > 0


def test_a_stop_far_from_the_goal_fails(split_room):
    ep = episode(starts=((1.0, 3.0, math.pi),))
    config = NavConfig(strategy="fbe", **GT)
    team = build_team(ep, split_room, config, None, seed=0)
    robot = team.robots[0]
    robot.reset()
    robot.step(Action.STOP)  # a real STOP, 4 m (and a wall) away from the chair
    rec = measure(ep, team, robot, 1, config, False)
    assert not rec["success"] and rec["outcome"] == "stopped_away" and rec["spl"] == 0.0
    assert rec["distance_to_goal"] == pytest.approx(rec["geodesic_distance"], abs=0.01) and rec["distance_to_goal"] > 2.0
    assert rec["soft_spl"] == 0.0  # no progress


def test_mron_success_by_the_second_robot():
    scene = room_scene(width=8.0, depth=3.0, objects=(("chair", 7.3, 1.5),))
    ep = episode(task="mron", starts=((0.5, 1.5, math.pi), (5.5, 1.5, 0.0)))  # robot 1 is near and facing it
    rec = run_episode(ep, NavConfig(task="mron", strategy="mcoconav", **GT), scene=scene)
    assert rec["success"] and rec["deciding_robot"] == 1 and rec["robots"] == 2
    assert rec["distances_to_goal"][0] > rec["distances_to_goal"][1]
    # SPL's l is the team's shortest path (robot 1's), p robot 1's walk
    assert rec["geodesic_distance"] < 2.0 and rec["spl"] > 0.3


def test_oracle_map_walks_close_to_the_shortest_path(split_room):
    ep = episode(starts=((1.0, 3.0, 0.0),))
    rec = run_episode(ep, NavConfig(strategy="oracle-map", **GT), scene=split_room)
    assert rec["success"] and rec["spl"] > 0.75
