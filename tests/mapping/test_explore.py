"""Frontiers, the FMM planner and FBE in the analytic two-room world."""

import math

import numpy as np
from scipy import ndimage

from plmd_cli.core.grid import GridSpec
from plmd_cli.mapping.explore import FrontierExplorer, explored_fraction, run_exploration
from plmd_cli.mapping.frontier import fill_small_holes, frontier_mask
from plmd_cli.mapping.mapper import SemanticMapper
from plmd_cli.mapping.planner import FMMPlanner, action_towards, geodesic_distance
from plmd_cli.world.types import Action, Pose

from tests.mapping.boxworld import Box, BoxSim

ROOM = (-4.0, -2.5, 4.0, 2.5)
WALLS = [Box(-0.05, -2.5, 0.05, -0.5, 2.5, -1), Box(-0.05, 0.4, 0.05, 2.5, 2.5, -1)]  # door y in [-0.5, 0.4]
GRID = GridSpec(140, 180, 0.05, -4.5, -3.5)


def test_frontier_cells_border_unknown_and_skip_pinholes():
    explored = np.zeros((20, 20), bool)
    explored[:, :10] = True
    explored[5, 5] = False  # a pinhole inside the seen area
    obstacle = np.zeros_like(explored)
    obstacle[15:, 9] = True  # an obstacle on the frontier line is not a frontier
    front = frontier_mask(explored, obstacle, max_hole_cells=4)
    assert front[:15, 9].all() and not front[15:, 9].any()
    assert not front[4:7, 4:7].any()
    assert frontier_mask(explored, obstacle)[4, 5]  # without hole filling the pinhole counts
    assert fill_small_holes(explored, 4)[5, 5]
    lab, n = ndimage.label(front, structure=np.ones((3, 3), bool))  # 8-connected, as the explorer
    assert n == 1 and (lab == 1).sum() == 15


def test_geodesic_distance_goes_around_a_wall():
    trav = np.ones((30, 30), bool)
    trav[5:30, 15] = False  # wall with a gap at the top
    src = np.zeros_like(trav)
    src[25, 10] = True
    d = geodesic_distance(trav, src)
    assert abs(d[25, 5] - 5) < 1.0
    assert d[25, 20] > 35  # must go up through the gap and down again
    assert np.isinf(d[~trav]).all()


def test_short_term_goal_steps_downhill_and_actions_turn_towards_it():
    planner = FMMPlanner()
    trav = np.ones((40, 40), bool)
    goal = np.zeros_like(trav)
    goal[20, 35] = True
    dist = planner.distance_to(trav, goal)
    stg, reached = planner.short_term_goal(dist, (20, 10))
    assert not reached and stg[1] == 15 and abs(stg[0] - 20) <= 1
    assert action_towards((20, 10), 0.0, stg, 30.0) == Action.MOVE_FORWARD
    assert action_towards((20, 10), math.pi / 2, stg, 30.0) == Action.TURN_RIGHT
    assert action_towards((20, 10), -math.pi / 2, stg, 30.0) == Action.TURN_LEFT
    assert planner.short_term_goal(dist, (20, 34))[1]


def test_fbe_explores_both_rooms():
    sim = BoxSim(ROOM, WALLS)
    mapper = SemanticMapper(GRID, 3)
    explorer = FrontierExplorer(mapper, sim.agent, seed=0)
    rows, cols = np.mgrid[0 : GRID.height, 0 : GRID.width]
    x, y = GRID.cell_to_world(rows, cols)
    nav = (x > ROOM[0] + 0.2) & (x < ROOM[2] - 0.2) & (y > ROOM[1] + 0.2) & (y < ROOM[3] - 0.2) & (np.abs(x) > 0.25)
    run_exploration(sim, None, Pose(-2.5, 1.0, 0.3), 150, mapper, explorer)
    assert explored_fraction(mapper, nav) >= 0.8
    right_room = nav & (x > 1.0)
    assert (mapper.explored & right_room).sum() / right_room.sum() >= 0.7  # it went through the door


def test_collisions_block_cells_ahead():
    sim = BoxSim(ROOM, WALLS)
    mapper = SemanticMapper(GRID, 3)
    explorer = FrontierExplorer(mapper, sim.agent)
    obs = sim.reset(None, Pose(-0.4, 1.5, 0.0))  # facing the wall, 0.35 m away
    mapper.reset(obs.pose)
    mapper.update(obs)
    explorer.follower.last_action = Action.MOVE_FORWARD
    obs = sim.step(Action.MOVE_FORWARD)
    assert obs.collided
    explorer.act(obs)
    r, c = GRID.world_to_cell(-0.4 + 0.23, 1.5)
    assert explorer.blocked[r, c]
