"""Completion API and `plmd complete`: anchoring, any size, batching, L^P, errors and exit codes."""

import json

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.synthetic import SyntheticConfig, synthetic_pair
from plmd_cli.diffusion.complete import Completer, decide_mode, majority_vote
from plmd_cli.diffusion.sample import sample_chains
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    FREE,
    OBSTACLE,
    UNKNOWN,
    labels_to_tensor,
    load_palette,
    read_label_map,
    write_label_map,
)

from .conftest import make_checkpoint

torch.set_num_threads(1)
PAL = load_palette("plmd")


@pytest.fixture(scope="module")
def completer(tiny_checkpoint):
    return Completer.load(tiny_checkpoint)


def _partial(seed, res=24, pad=((0, 0), (0, 0))):
    target, inp = synthetic_pair(np.random.default_rng(seed), PAL, SyntheticConfig(resolution=res))
    return np.pad(target, pad), np.pad(inp, pad)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10**6), h=st.integers(5, 40), w=st.integers(5, 40), steps=st.sampled_from([None, 3]),
       sampler=st.sampled_from(["sde", "ode"]))
def test_complete_never_changes_an_observed_cell(completer, seed, h, w, steps, sampler):
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, CATEGORY_BASE + PAL.n, size=(h, w)).astype(np.int16)
    labels[rng.random((h, w)) < 0.6] = UNKNOWN
    out = completer.complete_labels(labels, steps=steps, sampler=sampler, seed=seed)
    assert out.shape == labels.shape and out.dtype == np.int16
    observed = labels != UNKNOWN
    np.testing.assert_array_equal(out[observed], labels[observed])
    assert out.min() >= 0 and out.max() < CATEGORY_BASE + PAL.n


def test_majority_vote_takes_the_most_frequent_label_per_cell():
    rng = np.random.default_rng(0)
    draws = rng.integers(0, 5, size=(2, 5, 6, 7))
    voted = majority_vote(draws, 5)
    counts = np.stack([(draws == label).sum(1) for label in range(5)], axis=1)
    assert (np.take_along_axis(counts, voted[:, None].astype(np.int64), 1)[:, 0] == counts.max(1)).all()
    np.testing.assert_array_equal(majority_vote(np.array([[[[2]], [[1]]]]), 3), [[[1]]])  # tie: lower label


def test_samples_keep_observed_cells_and_are_seeded(completer):
    _, inp = _partial(4, pad=((3, 0), (0, 5)))
    voted = completer.complete_labels(inp, steps=3, seed=2, samples=3)
    observed = inp != UNKNOWN
    np.testing.assert_array_equal(voted[observed], inp[observed])
    np.testing.assert_array_equal(voted, completer.complete_labels(inp, steps=3, seed=2, samples=3))
    with pytest.raises(PlmdError, match="samples must be at least 1"):
        completer.complete_labels(inp, samples=0)


def test_completion_is_seeded(completer):
    _, inp = _partial(1, pad=((5, 11), (2, 0)))
    a = completer.complete_labels(inp, steps=4, seed=3)
    np.testing.assert_array_equal(a, completer.complete_labels(inp, steps=4, seed=3))


def test_batching_does_not_change_results(completer):
    maps = [_partial(s)[1] for s in range(3)]
    together = completer.complete_many(maps, steps=3, seed=9)
    alone = completer.complete_many(maps[:1], steps=3, seed=9)
    np.testing.assert_array_equal(together[0], alone[0])
    # At the chain level (images, not decoded labels): per-item generators make each item
    # independent of its batch mates, and different seeds give different chains.
    model = completer.model
    mu = torch.rand(2, 3, 16, 16)
    gens = lambda *seeds: [torch.Generator().manual_seed(s) for s in seeds]  # noqa: E731
    x2, c2 = sample_chains(model, mu, mu, 5, "sde", gens(1, 2))
    x1, c1 = sample_chains(model, mu[:1], mu[:1], 5, "sde", gens(1))
    torch.testing.assert_close(x2[:1], x1)
    torch.testing.assert_close(c2[:1], c1)
    assert (x2[0] - x2[1]).abs().max() > 1e-3 or (c2[0] - c2[1]).abs().max() > 1e-3


def test_empty_map_comes_back_unchanged(completer):
    empty = np.zeros((10, 12), dtype=np.int16)
    np.testing.assert_array_equal(completer.complete_labels(empty), empty)


def test_complete_tensor_returns_lp(completer):
    _, inp = _partial(2)
    lp = completer.complete_tensor(labels_to_tensor(inp, PAL.n), steps=3)
    assert lp.shape == (PAL.n + 2, *inp.shape) and lp.dtype == np.float32
    # Observed obstacle cells stay obstacles in C^P; S^P is one-hot where a category is predicted.
    obstacle = inp == 2
    assert (lp[PAL.n][obstacle] == 1).all()
    assert set(np.unique(lp)) <= {0.0, 1.0}
    with pytest.raises(PlmdError, match="shape"):
        completer.complete_tensor(np.zeros((5, 8, 8), np.float32))


@pytest.mark.parametrize("device", ["cpu"] + (["cuda"] if torch.cuda.is_available() else []))
def test_complete_tensor_takes_a_torch_tensor_with_grad(completer, device):
    """Another stack hands over its own map tensor: on any device, possibly part of a graph."""
    _, inp = _partial(2)
    array = labels_to_tensor(inp, PAL.n)
    tensor = torch.from_numpy(array).to(device).requires_grad_(True)
    lp = completer.complete_tensor(tensor, steps=3)
    assert torch.is_tensor(lp) and lp.device == tensor.device and not lp.requires_grad
    np.testing.assert_array_equal(lp.cpu().numpy(), completer.complete_tensor(array, steps=3))


def test_bad_inputs_are_plmd_errors(completer, tmp_path):
    with pytest.raises(PlmdError):
        completer.complete_labels(np.full((4, 4), 99, np.int16))
    with pytest.raises(PlmdError):
        completer.complete_labels(np.zeros((4, 4, 3), np.int16))
    with pytest.raises(PlmdError, match="steps"):
        completer.complete_labels(np.ones((4, 4), np.int16), steps=1000)
    with pytest.raises(PlmdError):
        Completer.load(tmp_path / "missing")


def test_damaged_or_mismatched_checkpoints_fail_clearly(tmp_path):
    ck = make_checkpoint(tmp_path / "ck")
    weights = ck / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-10])
    with pytest.raises(PlmdError, match="checksum"):
        Completer.load(ck)
    ck2 = make_checkpoint(tmp_path / "ck2")
    cfg = json.loads((ck2 / "config.json").read_text())
    cfg["palette_sha256"] = "0" * 64
    (ck2 / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(PlmdError, match="palette"):
        Completer.load(ck2)
    ck3 = make_checkpoint(tmp_path / "ck3")
    cfg = json.loads((ck3 / "config.json").read_text())
    cfg["model"]["arch"] = "small"  # weights no longer fit the architecture
    (ck3 / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(PlmdError, match="architecture"):
        Completer.load(ck3)
    (ck3 / "config.json").write_text("{not json")
    with pytest.raises(PlmdError, match="JSON"):
        Completer.load(ck3)


def test_cli_complete_file_and_folder(tiny_checkpoint, tmp_path, cli):
    _, inp = _partial(4, pad=((3, 0), (0, 6)))
    src = tmp_path / "in.png"
    write_label_map(src, inp, PAL)
    out, vec = tmp_path / "pred.png", tmp_path / "pred.npz"
    cap = cli("complete", src, "--out", out, "--checkpoint", tiny_checkpoint, "--steps", "3", "--vector", vec, "--json")
    assert cap.code == 0, cap.err
    result = json.loads(cap.out)
    assert result["maps"] == 1 and result["seconds"] > 0
    pred = read_label_map(out, PAL)
    np.testing.assert_array_equal(pred[inp != UNKNOWN], inp[inp != UNKNOWN])
    assert np.load(vec)["map"].shape == (PAL.n + 2, *inp.shape)
    folder = tmp_path / "maps"
    folder.mkdir()
    for s in range(2):
        write_label_map(folder / f"m{s}.png", _partial(s)[1], PAL)
    cap = cli("complete", folder, "--out", tmp_path / "preds", "--checkpoint", tiny_checkpoint, "--steps", "2")
    assert cap.code == 0, cap.err
    assert sorted(p.name for p in (tmp_path / "preds").iterdir()) == ["m0.png", "m1.png"]
    assert "completed 2 map(s)" in cap.err


def test_decide_mode_takes_the_argmax_or_calls_blocking_mass_over_a_threshold():
    # Labels: outside, free, obstacle, then categories; one map of four cells, the last observed.
    belief = np.zeros((1, CATEGORY_BASE + 2, 1, 4), np.float32)
    belief[0, :CATEGORY_BASE + 2, 0, 0] = [0.0, 0.7, 0.3, 0.0, 0.0]  # free wins the argmax
    belief[0, :CATEGORY_BASE + 2, 0, 1] = [0.0, 0.6, 0.1, 0.0, 0.3]  # blocking 0.4, most of it a category
    belief[0, :CATEGORY_BASE + 2, 0, 2] = [0.5, 0.4, 0.05, 0.05, 0.0]  # outside wins in both rules
    belief[0, FREE, 0, 3] = 1.0
    small = np.array([[[UNKNOWN, UNKNOWN, UNKNOWN, CATEGORY_BASE]]], np.int16)
    assert decide_mode(small, belief).tolist() == [[[FREE, FREE, UNKNOWN, CATEGORY_BASE]]]
    assert decide_mode(small, belief, 0.25).tolist() == [[[OBSTACLE, CATEGORY_BASE + 1, UNKNOWN, CATEGORY_BASE]]]
    assert decide_mode(small, belief, 0.35).tolist() == [[[FREE, CATEGORY_BASE + 1, UNKNOWN, CATEGORY_BASE]]]


def test_cli_complete_writes_the_posterior_mode_and_refuses_a_threshold_without_it(tmp_path, cli):
    ck = make_checkpoint(tmp_path / "cat", head="categorical")
    _, inp = _partial(4, res=16)
    src = tmp_path / "in.png"
    write_label_map(src, inp, PAL)
    outs = {}
    for name, extra in (("mode", ["--mode"]), ("high", ["--mode", "--obstacle-threshold", "0.99"])):
        cap = cli("complete", src, "--out", tmp_path / f"{name}.png", "--checkpoint", ck, "--steps", "2", *extra, "--json")
        assert cap.code == 0, cap.err
        outs[name] = read_label_map(tmp_path / f"{name}.png", PAL)
        np.testing.assert_array_equal(outs[name][inp != UNKNOWN], inp[inp != UNKNOWN])
    blocking = lambda m: ((m >= OBSTACLE) & (inp == UNKNOWN)).sum()  # noqa: E731
    # An untrained net spreads its belief over 18 labels, 16 of them blocking: the argmax is mostly
    # an object, while a 0.99 threshold calls (almost) nothing blocked.
    assert blocking(outs["high"]) < blocking(outs["mode"])
    code, _, err = cli("complete", src, "--out", tmp_path / "o.png", "--checkpoint", ck, "--obstacle-threshold", "0.3")
    assert code == 1 and "add --mode" in err


def test_cli_complete_palette_mismatch_and_bad_checkpoint_exit_1(tiny_checkpoint, tmp_path, cli):
    other = load_palette("semexp")
    src = tmp_path / "semexp.png"
    labels = np.ones((12, 12), np.int16)
    labels[:, :3] = CATEGORY_BASE + 1
    write_label_map(src, labels, other)
    assert other.label_colors()[CATEGORY_BASE + 1].tolist() != PAL.label_colors()[CATEGORY_BASE + 1].tolist()
    code, _, err = cli("complete", src, "--out", tmp_path / "o.png", "--checkpoint", tiny_checkpoint)
    assert code == 1 and "palette" in err
    code, _, err = cli("complete", src, "--out", tmp_path / "o.png", "--checkpoint", tmp_path)
    assert code == 1 and "checkpoint" in err


def test_content_crop_is_a_square_around_the_observations():
    from plmd_cli.diffusion.complete import content_crop, whole_map_crop

    obs = np.zeros((50, 80), bool)
    obs[10:20, 30:36] = True
    crop = content_crop(obs, margin=0.25)
    assert crop.size == 15  # 10 cells of extent + 2 x 25 %
    assert crop.top <= 10 and crop.top + crop.size >= 20 and crop.left <= 30 and crop.left + crop.size >= 36
    assert content_crop(obs, 0.25, min_size=32).size == 32
    assert content_crop(np.zeros((4, 4), bool), 0.25) is None
    c = whole_map_crop((50, 80))
    assert (c.top, c.left, c.size) == (-15, 0, 80)  # centred, padded with unknown rows


def test_view_of_and_unview_are_inverse_and_cover_the_eight_symmetries():
    from plmd_cli.diffusion.complete import DIHEDRAL_VIEWS, unview, view_of

    grid = np.arange(12, dtype=np.int16).reshape(1, 3, 4)
    seen = set()
    for turns, flip in DIHEDRAL_VIEWS:
        np.testing.assert_array_equal(unview(view_of(grid, turns, flip), turns, flip), grid)
        square = np.arange(9).reshape(3, 3)
        seen.add(view_of(square, turns, flip).tobytes())
    assert len(seen) == 8  # every view is a different symmetry of the square


def test_eight_views_make_a_oneshot_completion_equivariant(tmp_path):
    """The 8-view mean is over the whole dihedral group, so completing a turned map gives the turned
    completion; one view does not (an untrained net is not equivariant), so the test can fail."""
    from plmd_cli.diffusion.complete import view_of

    ck = make_checkpoint(tmp_path / "one", variant="oneshot")
    _, inp = _partial(3, res=16)
    turned = view_of(inp, 1, True)
    gaps = {}
    for views in (1, 8):
        completer = Completer.load(ck, views=views)
        a, b = completer.complete_all([inp]), completer.complete_all([turned])
        gaps[views] = np.abs(view_of(a[0].probabilities, 1, True) - b[0].probabilities).max()
        if views == 8:
            np.testing.assert_array_equal(view_of(a[0].labels, 1, True), b[0].labels)
            np.testing.assert_array_equal(a[0].labels, a[0].mode)  # a oneshot map is its mode
            np.testing.assert_array_equal(completer.complete_labels(inp), a[0].labels)  # without asking for beliefs
    assert gaps[8] < 1e-5 < gaps[1]


def test_views_change_a_diffusion_models_belief_but_not_its_sample(tmp_path):
    from plmd_cli.diffusion.complete import DIHEDRAL_VIEWS, map_seed, unview, view_of

    ck = make_checkpoint(tmp_path / "cat", head="categorical")
    _, inp = _partial(5, res=16)
    one, four = Completer.load(ck, precision="fp32"), Completer.load(ck, precision="fp32", views=4)
    a, b = one.complete_all([inp], steps=3, seed=2)[0], four.complete_all([inp], steps=3, seed=2)[0]
    np.testing.assert_array_equal(a.labels, b.labels)  # the sample is one chain in the input's own view
    seeds = [map_seed(2, 0)]
    mean = np.mean([unview(one.first_step_beliefs(view_of(inp[None], t, f), seeds, 3), t, f)
                    for t, f in DIHEDRAL_VIEWS[:4]], axis=0)[0]
    np.testing.assert_allclose(b.probabilities[:, inp == UNKNOWN],
                               mean[CATEGORY_BASE:CATEGORY_BASE + PAL.n][:, inp == UNKNOWN], atol=1e-6)
    assert not np.allclose(a.probabilities, b.probabilities)
    np.testing.assert_array_equal(b.mode[inp != UNKNOWN], inp[inp != UNKNOWN])


def test_views_refuse_a_count_outside_the_group_and_an_image_head(tmp_path, tiny_checkpoint, cli):
    with pytest.raises(PlmdError, match="views"):
        Completer.load(make_checkpoint(tmp_path / "cat", head="categorical"), views=3)
    with pytest.raises(PlmdError, match="image head"):
        Completer.load(tiny_checkpoint, views=8)
    _, inp = _partial(4, res=16)
    write_label_map(tmp_path / "in.png", inp, PAL)
    code, _, err = cli("complete", tmp_path / "in.png", "--out", tmp_path / "o.png", "--checkpoint",
                       tmp_path / "cat", "--views", "5")
    assert code == 1 and "--views must be one of 1, 2, 4, 8" in err and not (tmp_path / "o.png").exists()
    code, _, err = cli("complete", tmp_path / "in.png", "--out", tmp_path / "o.png", "--checkpoint",
                       tmp_path / "cat", "--views", "8")
    assert code == 1 and "add --mode" in err
    code, _, err = cli("complete", tmp_path / "in.png", "--out", tmp_path / "o.png", "--checkpoint",
                       tmp_path / "cat", "--views", "8", "--mode", "--steps", "2")
    assert code == 0, err
