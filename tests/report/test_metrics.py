"""Map metrics on hand-computed cases."""

import math

import numpy as np
import pytest

from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, UNKNOWN
from plmd_cli.report.metrics import (
    boundary_cells,
    boundary_f1,
    dilate,
    finite_psnr,
    goal_hit,
    obstacle_iou,
    psnr,
    semantic_miou,
)

A, B = CATEGORY_BASE, CATEGORY_BASE + 1


def test_psnr_hand_computed_and_identical():
    a = np.zeros((2, 2), np.uint8)
    b = a.copy()
    b[0, 0] = 10  # MSE = 100 / 4 = 25 -> 20 log10(255 / 5)
    assert psnr(b, a) == pytest.approx(20 * math.log10(255 / 5))
    assert psnr(a, a) == math.inf
    assert finite_psnr(psnr(a, a)) == 100.0
    # Region: only the changed cell -> MSE 100 -> 20 log10(25.5)
    region = np.zeros((2, 2), bool)
    region[0, 0] = True
    assert psnr(b, a, region) == pytest.approx(20 * math.log10(25.5))
    region[0, 0] = False
    region[1, 1] = True
    assert psnr(b, a, region) == math.inf
    assert math.isnan(psnr(b, a, np.zeros((2, 2), bool)))


def test_psnr_rgb_averages_over_channels():
    a = np.zeros((1, 2, 3), np.uint8)
    b = a.copy()
    b[0, 0, 0] = 255  # one of 6 values off by 255 -> MSE = 255^2 / 6
    assert psnr(b, a) == pytest.approx(10 * math.log10(6))


def test_obstacle_iou_counts_objects_as_obstacles():
    ref = np.array([[OBSTACLE, OBSTACLE, FREE, A]], np.int16)
    pred = np.array([[OBSTACLE, FREE, OBSTACLE, OBSTACLE]], np.int16)
    # ref obstacles {0,1,3}, pred {0,2,3}: inter 2, union 4
    assert obstacle_iou(pred, ref) == pytest.approx(0.5)
    region = np.array([[True, True, False, False]])
    assert obstacle_iou(pred, ref, region) == pytest.approx(0.5)  # inter {0}, union {0,1}
    free = np.full((1, 4), FREE, np.int16)
    assert math.isnan(obstacle_iou(free, free))


def test_semantic_miou_over_categories_present_in_either():
    ref = np.array([[A, A, B, FREE]], np.int16)
    pred = np.array([[A, B, B, B]], np.int16)
    # A: inter 1 / union 2 = 0.5; B: inter 1 / union 3 -> mean 5/12
    assert semantic_miou(pred, ref) == pytest.approx((0.5 + 1 / 3) / 2)
    # A category only the prediction hallucinates still counts (IoU 0).
    ref2 = np.array([[A, FREE]], np.int16)
    pred2 = np.array([[A, B]], np.int16)
    assert semantic_miou(pred2, ref2) == pytest.approx(0.5)
    assert math.isnan(semantic_miou(np.full((2, 2), FREE, np.int16), np.full((2, 2), UNKNOWN, np.int16)))


def test_boundary_cells_and_dilation():
    g = np.full((4, 4), FREE, np.int16)
    g[:, 2:] = OBSTACLE
    b = boundary_cells(g)
    assert b[:, 1].all() and b[:, 2].all() and not b[:, 0].any() and not b[:, 3].any()
    d = dilate(np.pad(np.ones((1, 1), bool), 3), 2)
    assert d.sum() == 13  # Euclidean disk of radius 2: 1 + 4 + 4 + 4


def test_boundary_f1_with_tolerance():
    ref = np.full((10, 10), FREE, np.int16)
    ref[:, 5:] = OBSTACLE  # boundary cells: columns 4 and 5
    assert boundary_f1(ref, ref) == 1.0
    shifted = np.full((10, 10), FREE, np.int16)
    shifted[:, 7:] = OBSTACLE  # boundary columns 6 and 7: 2 cells off
    assert boundary_f1(shifted, ref, tolerance=2) == 1.0
    # tolerance 1: pred col 6 matches ref col 5, col 7 does not -> P = 0.5; ref col 5 matches, col 4 does not -> R = 0.5
    assert boundary_f1(shifted, ref, tolerance=1) == pytest.approx(0.5)
    assert boundary_f1(shifted, ref, tolerance=0) == 0.0
    flat = np.full((10, 10), FREE, np.int16)
    assert boundary_f1(flat, ref) == 0.0
    assert math.isnan(boundary_f1(flat, flat))


def test_goal_hit_within_one_metre():
    ref = np.full((50, 50), FREE, np.int16)
    ref[10, 10] = A
    # 0.05 m cells: 20 cells = 1 m
    assert goal_hit((10, 30), ref, A, 0.05) is True
    assert goal_hit((10, 31), ref, A, 0.05) is False
    assert goal_hit((22, 26), ref, A, 0.05) is True  # hypot(12, 16) = 20 cells
    assert goal_hit(None, ref, A, 0.05) is False
    assert goal_hit((0, 0), ref, B, 0.05) is None
