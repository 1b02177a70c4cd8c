"""The banded goal field a step reads equals the whole field wherever a step can look."""

import numpy as np
import pytest

from plmd_cli.mapping.planner import FMMPlanner, distance_to_reach, geodesic_distance


def _maze(seed: int, size: int = 160) -> np.ndarray:
    """Free floor with random wall segments: long detours between cells that are close."""
    rng = np.random.default_rng(seed)
    trav = np.ones((size, size), dtype=bool)
    for _ in range(40):
        r, c = rng.integers(0, size, 2)
        if rng.random() < 0.5:
            trav[r, max(0, c - 40) : c + 40] = False
        else:
            trav[max(0, r - 40) : r + 40, c] = False
    return trav


@pytest.mark.parametrize("seed", range(6))
def test_banded_field_is_exact_on_every_cell_nearer_the_goal_than_the_agent(seed):
    trav = _maze(seed)
    rng = np.random.default_rng(100 + seed)
    free = np.argwhere(trav)
    goal = np.zeros_like(trav)
    for r, c in free[rng.choice(len(free), 3, replace=False)]:
        goal[r, c] = True
    agent = tuple(int(v) for v in free[rng.integers(len(free))])
    whole = geodesic_distance(trav, goal)
    banded = distance_to_reach(trav, goal, agent)
    assert banded[agent] == whole[agent]
    near = whole <= whole[agent]
    assert np.array_equal(banded[near], whole[near])
    # and so the step it takes is the same one
    planner = FMMPlanner()
    assert planner.short_term_goal(banded, agent) == planner.short_term_goal(whole, agent)
    stg, _ = planner.short_term_goal(whole, agent)
    assert planner.heading_target(banded, trav, agent, stg) == planner.heading_target(whole, trav, agent, stg)


def test_banded_field_marches_less_than_the_whole_window_for_a_near_goal():
    trav = np.ones((300, 300), dtype=bool)
    goal = np.zeros_like(trav)
    goal[150, 160] = True
    banded = distance_to_reach(trav, goal, (150, 150))
    assert banded[150, 150] == pytest.approx(10.0, abs=0.5)
    assert np.isinf(banded[0, 0])  # far corners were never marched


def test_banded_field_reports_an_agent_cut_off_from_the_goal():
    trav = np.ones((120, 120), dtype=bool)
    trav[:, 60] = False  # a wall from edge to edge
    goal = np.zeros_like(trav)
    goal[10, 100] = True
    banded = distance_to_reach(trav, goal, (10, 20))
    assert np.isinf(banded[10, 20])
    assert np.array_equal(np.isfinite(banded), np.isfinite(geodesic_distance(trav, goal)))


@pytest.mark.parametrize("band", [5.0, 22.0, 60.0])
def test_a_banded_march_is_exact_inside_its_band_and_unknown_beyond(band):
    trav = _maze(7)
    src = np.zeros_like(trav)
    src[80, 80] = True
    trav[80, 80] = True
    whole, banded = geodesic_distance(trav, src), geodesic_distance(trav, src, band)
    inside = whole < band
    assert inside.sum() > 1
    assert np.array_equal(banded[inside], whole[inside])
    assert np.isinf(banded[whole > band + 2]).all()
