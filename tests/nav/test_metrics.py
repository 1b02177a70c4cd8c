"""SPL, SoftSPL and path length against numbers worked out by hand."""

import math

import pytest

from plmd_cli.nav.metrics import path_length, soft_spl, spl, summarize


def test_spl_on_a_hand_computed_path():
    walked = path_length([(0.0, 0.0), (3.0, 0.0), (3.0, 4.0)])  # 3 m east, then 4 m north
    assert walked == pytest.approx(7.0)
    shortest = 5.0  # the straight diagonal
    assert spl(True, shortest, walked) == pytest.approx(5 / 7)
    assert spl(False, shortest, walked) == 0.0
    assert spl(True, shortest, 4.0) == 1.0  # a path shorter than l (rounding) caps at 1
    assert spl(True, math.inf, walked) == 0.0


def test_soft_spl_rewards_progress_without_a_stop():
    # started 10 m from the goal, ended 2 m from it after walking 12 m: 0.8 progress, 10/12 efficiency
    assert soft_spl(10.0, 2.0, 12.0) == pytest.approx(0.8 * 10 / 12)
    assert soft_spl(10.0, 15.0, 12.0) == 0.0  # moved away
    assert soft_spl(0.0, 0.0, 1.0) == 0.0


def test_summary_means_and_plmd_share():
    recs = [{"success": True, "spl": 0.5, "soft_spl": 0.6, "distance_to_goal": 0.1, "steps": 100, "wall_s": 8.0,
             "plmd_s": 2.0, "plmd_calls": 2},
            {"success": False, "spl": 0.0, "soft_spl": 0.2, "distance_to_goal": None, "steps": 500, "wall_s": 12.0,
             "plmd_s": 0.0, "plmd_calls": 0}]
    s = summarize(recs)
    assert s["success"] == 0.5 and s["spl"] == 0.25 and s["distance_to_goal"] == pytest.approx(0.1)
    assert s["plmd_share"] == pytest.approx(0.1) and s["episodes_per_min"] == pytest.approx(6.0)
