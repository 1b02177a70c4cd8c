"""Mapper geometry against an analytic ray caster (tests/mapping/boxworld.py)."""

import math

import numpy as np
from scipy import ndimage

from plmd_cli.core.grid import GridSpec
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE
from plmd_cli.mapping.mapper import SemanticMapper, camera_points
from plmd_cli.world.types import Pose, SensorSpec

from tests.mapping.boxworld import Box, render

GRID = GridSpec(120, 120, 0.05, -3.0, -3.0)
ROOM = (-2.5, -2.0, 2.5, 2.0)
TABLE = Box(0.8, 0.5, 1.4, 1.1, 0.7, 1)  # category 1, 70 cm high
PILLAR = Box(-1.5, -1.2, -1.0, -0.6, 1.0, -1)  # plain obstacle
LOW = Box(-0.5, 1.0, 0.0, 1.5, 0.15, -1)  # below the obstacle band: must stay free


def footprint(box: Box) -> np.ndarray:
    m = np.zeros(GRID.shape, bool)
    r0, c0 = GRID.world_to_cell(box.x0, box.y0)
    r1, c1 = GRID.world_to_cell(box.x1 - 1e-9, box.y1 - 1e-9)
    m[r0 : r1 + 1, c0 : c1 + 1] = True
    return m


def true_obstacles() -> np.ndarray:
    xx, yy = GRID.cell_to_world(*np.mgrid[0 : GRID.height, 0 : GRID.width])
    outside = (xx < ROOM[0]) | (xx > ROOM[2]) | (yy < ROOM[1]) | (yy > ROOM[3])
    return outside | footprint(TABLE) | footprint(PILLAR)


def turn_in_place(mapper: SemanticMapper, x: float, y: float) -> None:
    mapper.reset(Pose(x, y, 0.0))
    for k in range(12):  # 12 x 30 degrees
        mapper.update(render(Pose(x, y, k * math.pi / 6), ROOM, [TABLE, PILLAR, LOW]))


def test_camera_points_flat_floor_heights():
    sensor = SensorSpec()
    obs = render(Pose(0, 0, 0), (-10, -10, 10, 10), [], sensor)
    pts, _ = camera_points(obs.depth, sensor, 0.0)
    # every valid pixel sees the floor, so heights are ~0 and ranges within the depth limits
    assert pts.shape[0] > 1000
    assert np.abs(pts[:, 2]).max() < 1e-6
    assert pts[:, 0].min() >= sensor.min_depth_m - 1e-6


def test_elevation_tilt_is_undone():
    sensor = SensorSpec()
    obs = render(Pose(0, 0, 0, elevation=-math.radians(30)), (-10, -10, 10, 10), [], sensor)
    pts, _ = camera_points(obs.depth, sensor, -math.radians(30))
    assert np.abs(pts[:, 2]).max() < 1e-6


def test_360_turn_matches_room_geometry():
    """Tolerance: mapped obstacles lie within 1 cell (5 cm) of a true obstacle (>= 98 %), category
    cells within 1 cell of the table (100 %) and cover >= 50 % of its top, no free cell inside an
    obstacle, and the low box (15 cm) is never an obstacle."""
    mapper = SemanticMapper(GRID, 3, SensorSpec(), category_map=[0, 1, 2])
    turn_in_place(mapper, 0.0, -0.3)
    labels = mapper.labels()
    truth = true_obstacles()
    near_truth = ndimage.binary_dilation(truth, iterations=1)
    obst = (labels == OBSTACLE) | (labels >= CATEGORY_BASE)
    assert obst.sum() > 200
    assert (obst & near_truth).sum() / obst.sum() >= 0.98

    cat = labels == CATEGORY_BASE + 1
    table = footprint(TABLE)
    assert cat.sum() > 0
    assert (cat & ndimage.binary_dilation(table)).sum() == cat.sum()
    assert (cat & table).sum() / table.sum() >= 0.5
    assert not (labels >= CATEGORY_BASE)[~ndimage.binary_dilation(table)].any()

    free = labels == FREE
    assert not (free & ndimage.binary_erosion(truth)).any()
    low = footprint(LOW)
    assert not obst[low].any()

    # walls in view: most of the wall ring within 5 m gets seen
    ring = truth & ~ndimage.binary_erosion(truth) & ~(footprint(TABLE) | footprint(PILLAR))
    room_edge = ring & ndimage.binary_dilation(~truth, iterations=1)
    assert (obst & room_edge).sum() / room_edge.sum() >= 0.6


def test_channels_and_positions():
    mapper = SemanticMapper(GRID, 3)
    turn_in_place(mapper, 0.0, -0.3)
    t = mapper.map_tensor
    assert t.shape == (7, 120, 120) and t.dtype == np.float32
    assert set(np.unique(t)) <= {0.0, 1.0}
    r, c = GRID.world_to_cell(0.0, -0.3)
    assert t[mapper.CURRENT_CHANNEL, r, c] == 1 and t[mapper.PAST_CHANNEL, r, c] == 1
    assert t[mapper.EXPLORED_CHANNEL, r, c] == 1


def test_category_map_drops_and_remaps():
    mapper = SemanticMapper(GRID, 3, category_map=[0, 2, -1])  # scene cat 1 -> channel 2
    turn_in_place(mapper, 0.0, -0.3)
    labels = mapper.labels()
    assert (labels == CATEGORY_BASE + 2).any()
    assert not (labels == CATEGORY_BASE + 1).any()
