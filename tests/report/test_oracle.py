"""The layout oracles of `plmd evaluate`: beliefs from furniture redraws of the embedded houses."""

import numpy as np
import pytest

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.store import open_dataset
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN
from plmd_cli.report.evaluate import EvaluateConfig, evaluate
from plmd_cli.report.oracle import LayoutOracle, house_seed
from tests.conftest import run_cli

TINY = ["--scenes", "2", "--steps", "30", "--every", "10", "--resolution", "32", "--seed", "1"]


@pytest.fixture(scope="module")
def houses(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle") / "data"
    r = run_cli("collect", *TINY, "--out", out)
    assert r.returncode == 0, r.stderr
    return out


def test_oracle_shares_are_shares_of_the_redraws_inside_the_house(houses):
    ds = open_dataset(houses)
    oracle = LayoutOracle(ds, furnishings=4)
    for rec in ds.records[:3]:
        truth = ds.read(rec, "truth")
        shares = oracle.shares(rec, truth)
        for name, b in shares.items():
            assert b.shape == (CATEGORY_BASE + ds.palette.n, *truth.shape)
            np.testing.assert_allclose(b * 4, np.round(b * 4), atol=1e-6)  # a share of 4 maps
            np.testing.assert_allclose(b.sum(0), 1.0, atol=1e-6)  # each redrawn cell holds one label
            # The rooms are kept: the outside stays outside and holds no furniture.
            assert (b[UNKNOWN][truth == UNKNOWN] == 1).all() and not b[CATEGORY_BASE:, truth == UNKNOWN].any(), name
        # The layout oracle keeps each room's type: where the true map has furniture, its redraws mostly do too.
        furnished = truth >= CATEGORY_BASE
        assert shares["layout_oracle"][CATEGORY_BASE:].sum(0)[furnished].mean() > 0.3


def test_evaluate_scores_the_oracles_mode_and_goal_probabilities_when_asked(houses, tmp_path):
    cfg = EvaluateConfig(data=str(houses), variants=("chance", "free", "layout_oracle", "walls_oracle"),
                         oracle_furnishings=4, examples=1)
    doc = evaluate(cfg, tmp_path / "run")
    agg = doc["aggregate"]
    trials = sum(len(r["variants"]["chance"]["goal_hits"]) for r in doc["records"])
    assert trials > 0, "the test needs a hidden goal"
    for name in ("layout_oracle", "walls_oracle"):
        assert 0 <= agg[name]["goal_hit_rate_prob"] <= 1 and agg[name]["goal_trials_prob"] == trials
    # Knowing every unseen wall and door, both oracles' maps beat filling the unknown as free.
    for name in ("layout_oracle", "walls_oracle"):
        assert agg[name]["obstacle_iou"] > agg["free"]["obstacle_iou"] and agg[name]["psnr"] > agg["free"]["psnr"]
    assert (tmp_path / "run" / "examples").is_dir() and any((tmp_path / "run" / "examples").glob("*_layout_oracle.png"))
    assert "layout_oracle" not in EvaluateConfig(data=str(houses)).resolved_variants()  # asked for by name only


def test_a_pair_the_house_does_not_reproduce_is_refused(houses, tmp_path):
    ds = open_dataset(houses)
    rec = ds.records[0]
    truth = ds.read(rec, "truth").copy()
    truth[truth == UNKNOWN] = CATEGORY_BASE  # not this house's true map any more
    with pytest.raises(PlmdError, match="does not reproduce"):
        LayoutOracle(ds, furnishings=1).shares(rec, truth)
    with pytest.raises(PlmdError, match="not an embedded procedural house"):
        house_seed("apartment_1")
