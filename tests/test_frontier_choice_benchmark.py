"""benchmarks/frontier_choice.py's offline scoring: which piece a rule picks, and how well a per-piece
number ranks the goal's piece above the others (hand-made decisions, no navigation)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    "frontier_choice", Path(__file__).resolve().parents[1] / "benchmarks" / "frontier_choice.py")
fc = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(fc)


def _decision(episode: str, pieces: dict) -> dict:
    """pieces: {k: (model mass, uniform mass, truth mass)}, all at 4 m."""
    return {"episode": episode, "pieces": {k: {"model": (m, 4.0), "uniform": (u, 4.0), "truth": (t, 4.0 if t else float("inf"))}
                                           for k, (m, u, t) in pieces.items()}}


def test_the_geometric_mixture_moves_from_the_control_to_the_model():
    # Piece 0: much unknown area, little model mass; piece 1 the other way round.
    d = _decision("e", {"0": (0.1, 0.8, 1.0), "1": (0.9, 0.2, 0.0)})["pieces"]
    assert fc.choose_geometric(d, 0.0) == "0" and fc.choose(d, 0.0) == "0"
    assert fc.choose_geometric(d, 1.0) == "1" and fc.choose(d, 1.0) == "1"
    assert fc.choose_geometric(d, 0.25) == "0"  # 0.1^.25 0.8^.75 = 0.48 > 0.9^.25 0.2^.75 = 0.29


def test_discrimination_counts_pairs_of_a_goal_piece_and_another_with_ties_as_half():
    decisions = [_decision("a", {"0": (0.2, 0.6, 1.0), "1": (0.8, 0.4, 0.0)}),  # area right, model wrong
                 _decision("b", {"0": (0.5, 0.5, 1.0), "1": (0.5, 0.5, 0.0)})]  # all tied
    got = fc.discrimination(decisions)
    assert got["pairs"] == 2
    assert got["uniform_mass"] == 0.75 and got["model_mass"] == 0.25 and got["model_over_uniform"] == 0.25
    assert fc.discrimination([_decision("c", {"0": (0.5, 0.5, 1.0)})]) == {"pairs": 0}  # no piece to compare with
