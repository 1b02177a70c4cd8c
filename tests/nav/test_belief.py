"""Frontier values from a goal belief (plmd_cli.nav.belief) and the assist steering by them."""

import math

import numpy as np
import pytest

from plmd_cli.nav.belief import best, frontier_values, shares


def _two_rooms(mass_top: float, mass_bottom: float, reach_top: float = 20.0, reach_bottom: float = 20.0):
    """A 120 x 120 grid: the left half seen, the right half unknown and split by a believed wall
    into a top and a bottom room; one frontier piece opens each room."""
    unknown = np.zeros((120, 120), bool)
    unknown[:, 60:] = True
    blocked = np.zeros_like(unknown)
    blocked[58:62, 60:] = True
    p = np.zeros((120, 120))
    p[20:30, 90:100] = mass_top / 100
    p[90:100, 90:100] = mass_bottom / 100
    pieces = [np.array([[r, 59] for r in range(20, 40)]), np.array([[r, 59] for r in range(80, 100)])]
    reach = [np.full(20, reach_top), np.full(20, reach_bottom)]
    return pieces, reach, p, unknown, blocked


def test_the_mass_behind_each_frontier_is_the_mass_of_the_room_it_opens():
    pieces, reach, p, unknown, blocked = _two_rooms(0.3, 0.6)
    values = frontier_values(pieces, reach, p, unknown, blocked, 0.05)
    by_piece = {v.piece: v for v in values}
    assert by_piece[0].mass == pytest.approx(0.3) and by_piece[1].mass == pytest.approx(0.6)
    assert best(values).piece == 1
    assert shares(values) == pytest.approx({0: 1 / 3, 1: 2 / 3})
    # cost: the robot's reach plus the walk from the frontier to the goal's cells, in metres
    assert 0.05 * 20 < by_piece[1].cost_m < 0.05 * (20 + 60)


def test_a_far_frontier_loses_to_a_near_one_with_less_mass_per_metre():
    pieces, reach, p, unknown, blocked = _two_rooms(0.4, 0.6, reach_top=10.0, reach_bottom=900.0)
    values = frontier_values(pieces, reach, p, unknown, blocked, 0.05)
    top = best(values)
    assert top.piece == 0  # 0.4 at ~3 m beats 0.6 at ~48 m
    assert top.value == pytest.approx(top.mass / (top.cost_m + 1.0))


def test_without_mass_or_reach_there_is_no_choice():
    pieces, reach, p, unknown, blocked = _two_rooms(0.0, 0.0)
    assert best(frontier_values(pieces, reach, p, unknown, blocked, 0.05)) is None
    pieces, reach, p, unknown, blocked = _two_rooms(0.3, 0.6)
    reach[1][:] = np.inf  # the bottom piece cannot be reached: its room is reached through the top one
    values = frontier_values(pieces, reach, p, unknown, blocked, 0.05)
    assert [v.piece for v in values] == [0] and values[0].mass == pytest.approx(0.9)


def test_the_cell_to_head_for_skips_the_blind_ring():
    pieces, reach, p, unknown, blocked = _two_rooms(0.3, 0.6)
    reach[1] = np.arange(20, dtype=float)  # cell k of the bottom piece is k cells away
    v = {v.piece: v for v in frontier_values(pieces, reach, p, unknown, blocked, 0.05, min_reach_cells=5)}[1]
    assert v.cell == (85, 59)


def test_the_first_step_belief_is_the_chains_first_step(tiny_categorical_checkpoint):
    from plmd_cli.diffusion.complete import Completer
    from tests.conftest import house_like_labels

    completer = Completer.load(tiny_categorical_checkpoint, precision="fp32")
    maps = [house_like_labels(40, 48, seed=s) for s in (0, 1)]
    chain = completer.complete_all(maps, steps=5, seed=4)
    first = completer.beliefs(maps, steps=5, seed=4)
    for c, f in zip(chain, first):
        np.testing.assert_array_equal(c.probabilities, f.probabilities)
        np.testing.assert_array_equal(c.mode, f.mode)
        np.testing.assert_array_equal(f.labels, f.mode)


@pytest.mark.parametrize("goal", ["frontier", "blend"])
@pytest.mark.parametrize("strategy", ["fbe", "prior"])
def test_the_assist_steers_by_frontier_values(tiny_categorical_checkpoint, goal, strategy, monkeypatch):
    from plmd_cli.nav.assist import PlmdAssist
    from plmd_cli.nav.config import AssistConfig, NavConfig
    from plmd_cli.nav.episode import run_episode
    from tests.nav.worlds import episode, room_scene

    asked = []
    original = PlmdAssist.frontier_values

    def spy(self, *args, **kwargs):
        values = original(self, *args, **kwargs)
        asked.append(values)
        return values

    monkeypatch.setattr(PlmdAssist, "frontier_values", spy)
    scene = room_scene(width=6.0, depth=4.0, objects=(("chair", 5.0, 3.2),), split_at=3.0, door=(0.2, 1.4))
    cfg = AssistConfig(checkpoint=str(tiny_categorical_checkpoint), goal=goal, belief="first-step", diffuse=(2, 5), steps=3)
    rec = run_episode(episode(starts=((1.0, 3.0, math.pi),)), NavConfig(strategy=strategy, semantics="gt", max_steps=25),
                      cfg, scene=scene)
    assert rec["plmd_calls"] >= 1 and rec["plmd_candidates"] == 0  # the belief steers; no candidate is made
    assert any(v for v in asked), "no frontier choice read the belief"


def test_mcoconav_robots_read_their_beliefs(tiny_categorical_checkpoint, monkeypatch):
    from plmd_cli.nav.assist import PlmdAssist
    from plmd_cli.nav.config import AssistConfig, NavConfig
    from plmd_cli.nav.episode import run_episode
    from tests.nav.worlds import episode, room_scene

    asked = []
    original = PlmdAssist.frontier_values
    monkeypatch.setattr(PlmdAssist, "frontier_values",
                        lambda self, *a, **k: asked.append(self) or original(self, *a, **k))
    scene = room_scene(width=6.0, depth=4.0, objects=(("chair", 5.0, 3.2),), split_at=3.0, door=(0.2, 1.4))
    cfg = AssistConfig(checkpoint=str(tiny_categorical_checkpoint), goal="frontier", belief="first-step", diffuse=(2, 5), steps=3)
    rec = run_episode(episode(task="mron", starts=((1.0, 3.0, math.pi), (1.0, 1.0, 0.0))),
                      NavConfig(task="mron", strategy="mcoconav", semantics="gt", max_steps=30), cfg, scene=scene)
    assert rec["plmd_calls"] >= 2 and asked


def test_the_uniform_control_spreads_the_goal_over_the_completion_window():
    from plmd_cli.labelmap import FREE, UNKNOWN
    from plmd_cli.nav.assist import uniform_belief

    labels = np.full((100, 100), UNKNOWN, dtype=np.int16)
    labels[40:60, 40:60] = FREE  # 20 cells seen: the window grows by 5 on each side
    probs = uniform_belief(labels, 2, 5)
    assert probs.shape == (5, 100, 100) and probs[[0, 1, 3, 4]].sum() == 0
    assert probs[2, 35:65, 35:65].sum() == 30 * 30 - 20 * 20 and probs[2].sum() == probs[2, 35:65, 35:65].sum()
    assert not probs[2, 40:60, 40:60].any()  # seen cells hold no goal mass


def test_the_uniform_control_calls_no_model(monkeypatch):
    from plmd_cli.nav import assist
    from plmd_cli.nav.config import AssistConfig, NavConfig
    from plmd_cli.nav.episode import run_episode
    from tests.nav.worlds import episode, room_scene

    monkeypatch.setattr(assist, "get_completer", lambda *a, **k: pytest.fail("the control loaded a model"))
    scene = room_scene(width=6.0, depth=4.0, objects=(("chair", 5.0, 3.2),), split_at=3.0, door=(0.2, 1.4))
    cfg = AssistConfig(checkpoint="/nonexistent", belief="uniform", diffuse=(2, 5))
    rec = run_episode(episode(starts=((1.0, 3.0, math.pi),)), NavConfig(semantics="gt", max_steps=20), cfg, scene=scene)
    assert rec["plmd_calls"] >= 1 and rec["plmd_candidates"] == 0
    with pytest.raises(Exception, match="control"):
        AssistConfig(checkpoint="x", belief="uniform", goal="candidate")
