"""The categorical head, the oneshot baseline and the bf16 path, each end to end on tiny models."""

import numpy as np
import pytest
import torch

from plmd_cli.diffusion.checkpoint import load_checkpoint
from plmd_cli.diffusion.complete import Completer
from plmd_cli.diffusion.device import cpu_supports_bf16
from plmd_cli.diffusion.model import ModelConfig, PlmdModel
from plmd_cli.diffusion.train import TrainConfig, train
from plmd_cli.labelmap import CATEGORY_BASE, UNKNOWN, load_palette

torch.set_num_threads(1)
PAL = load_palette("plmd")


def _cfg(data, out, **kw):
    base = dict(arch="tiny", T=10, batch_size=2, steps=3, ckpt_every=10**6, val_every=10**6, val_steps=2,
                precision="fp32")
    return TrainConfig.from_flat(data=str(data), out=str(out), **{**base, **kw})


@pytest.mark.parametrize("kind", ["semantic", "obstacle", "combined"])
def test_categorical_x0_is_a_convex_mix_of_the_chains_palette_colours(kind):
    """Whatever the logits, x0_hat lies in the convex hull of the colours the chain can draw: it
    is sum_k p_k colour_k with p a softmax, recovered here by least squares."""
    variant = "ir-sde" if kind == "combined" else "plmd"
    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(variant=variant, arch="tiny", resolution=16, T=10, head="categorical"), PAL)
    net = model.guide_net if kind == "obstacle" else model.main_net
    for p in net.parameters():
        torch.nn.init.normal_(p, std=0.5)  # far from the zero-initialised identity path
    mu = torch.rand(2, 3, 16, 16)
    xt = mu + 0.1 * torch.randn_like(mu)
    t = torch.tensor([3, 9])
    guide = torch.rand(2, 3, 16, 16) if net is model.main_net and model.has_guide else None
    noise, logits = net(xt, mu, t, guide, with_logits=True) if guide is not None else net(xt, mu, t, with_logits=True)
    colors = model.codec.candidates[kind][0]
    assert logits.shape == (2, colors.shape[0], 16, 16)
    x0_hat = model.sde.x0_from_noise(xt, noise, mu, t)
    probs = logits.softmax(1)
    torch.testing.assert_close(x0_hat, torch.einsum("bkhw,kc->bchw", probs, colors), atol=2e-4, rtol=0)
    lo, hi = colors.min(0).values[None, :, None, None], colors.max(0).values[None, :, None, None]
    assert ((x0_hat >= lo - 2e-4) & (x0_hat <= hi + 2e-4)).all()


def test_untrained_categorical_denoiser_reads_the_class_off_a_clean_x_t():
    """The likelihood term makes x_t at t = 1 decide a cell's class before any training; at t = T
    it says (almost) nothing and the net's own logits decide."""
    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10, head="categorical"), PAL)
    labels = torch.randint(0, CATEGORY_BASE + PAL.n, (2, 16, 16))
    x0, mu = model.codec.guide(labels), torch.ones(2, 3, 16, 16)
    x1 = model.sde.sample_xt(x0, mu, 1, torch.randn_like(x0))
    _, logits = model.guide_net(x1, mu, 1, with_logits=True)
    assert torch.equal(logits.argmax(1), model.codec.classes(labels, "obstacle"))
    xT = model.sde.sample_xt(x0, mu, 10, torch.randn_like(x0))
    _, logits_T = model.guide_net(xT, mu, 10, with_logits=True)
    assert logits_T.softmax(1).max(1).values.mean() < 0.9  # no certainty from pure noise


def test_categorical_plmd_trains_samples_and_gives_probabilities(tiny_dataset, tmp_path):
    train(_cfg(tiny_dataset, tmp_path / "ck", head="categorical", t_sampling="late"))
    completer = Completer.load(tmp_path / "ck")
    assert completer.model.cfg.head == "categorical"
    inp = np.full((16, 16), UNKNOWN, np.int16)
    inp[:, :6] = 1
    inp[2:4, 2:4] = CATEGORY_BASE + 3
    [(pred, probs)] = completer.complete_with_probabilities([inp], steps=3)
    assert (pred[inp != UNKNOWN] == inp[inp != UNKNOWN]).all()
    assert probs.shape == (PAL.n, 16, 16) and probs.dtype == np.float32
    unknown = inp == UNKNOWN
    assert (probs[:, unknown] >= 0).all() and (probs[:, unknown].sum(0) <= 1 + 1e-5).all()
    assert probs[:, unknown].max() > 0  # a softmax gives every category some mass
    assert (probs[3][2:4, 2:4] == 1).all() and (probs[:, 0, 0] == 0).all()  # observed cells: their own label
    [done] = completer.complete_all([inp], steps=3)
    np.testing.assert_array_equal(done.labels, pred)  # the same chain run
    assert (done.mode[inp != UNKNOWN] == inp[inp != UNKNOWN]).all()
    assert done.mode.max() < CATEGORY_BASE + PAL.n
    # The first step alone gives the belief that mode came from (a 16 px map is its own frame).
    from plmd_cli.diffusion.complete import map_seed

    belief = completer.first_step_beliefs(inp[None], [map_seed(0, 0)], steps=3)[0]
    np.testing.assert_array_equal(np.where(unknown, belief.argmax(0), inp), done.mode)


def test_label_probabilities_combine_the_two_chains_into_one_distribution():
    from plmd_cli.diffusion.sample import label_probabilities
    from plmd_cli.labelmap import FREE, OBSTACLE

    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=4, head="categorical"), PAL)
    g = torch.Generator().manual_seed(0)
    main = torch.rand(2, 1 + PAL.n, 4, 4, generator=g).softmax(1)  # white, then the categories
    guide = torch.rand(2, 3, 4, 4, generator=g).softmax(1)  # unknown, free, obstacle
    labels = label_probabilities(model, main, guide)
    assert labels.shape == (2, CATEGORY_BASE + PAL.n, 4, 4)
    torch.testing.assert_close(labels.sum(1), torch.ones(2, 4, 4))
    torch.testing.assert_close(labels[:, CATEGORY_BASE:], main[:, 1:])
    for k, label in enumerate((UNKNOWN, FREE, OBSTACLE)):
        torch.testing.assert_close(labels[:, label], main[:, 0] * guide[:, k])


def test_oneshot_baseline_trains_end_to_end_and_predicts_in_one_pass(tiny_dataset, tmp_path):
    summary = train(_cfg(tiny_dataset, tmp_path / "one", variant="oneshot", steps=4))
    assert list(summary["stages"]) == ["semantic"] and summary["stages"]["semantic"]["done"]
    model, cfg = load_checkpoint(tmp_path / "one")
    assert model.cfg.spec.oneshot and model.guide_net is None and cfg["model"]["variant"] == "oneshot"
    completer = Completer(model, cfg)
    inp = np.full((16, 16), UNKNOWN, np.int16)
    inp[:8] = 1
    a = completer.complete_labels(inp, seed=0)
    b = completer.complete_labels(inp, seed=5)
    np.testing.assert_array_equal(a, b)  # no noise anywhere: the seed changes nothing
    assert (a[:8] == 1).all() and (a[8:] != UNKNOWN).any()


@pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no native bf16")
def test_bf16_autocast_trains_and_samples(tiny_dataset, tmp_path):
    summary = train(_cfg(tiny_dataset, tmp_path / "bf16", precision="bf16", head="categorical"))
    assert summary["precision"] == "bf16"
    assert all(np.isfinite(s["final_loss"]) for s in summary["stages"].values())
    completer = Completer.load(tmp_path / "bf16")
    inp = np.full((16, 16), UNKNOWN, np.int16)
    inp[:, :5] = 2
    pred = completer.complete_labels(inp, steps=2)
    assert (pred[:, :5] == 2).all() and pred.dtype == np.int16


def test_first_step_belief_is_the_full_runs_first_step_at_the_same_steps():
    from plmd_cli.diffusion.sample import first_step_belief, predict_labels

    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10, head="categorical"), PAL).eval()
    inp = torch.full((2, 16, 16), UNKNOWN, dtype=torch.long)
    inp[:, :6] = CATEGORY_BASE  # a seen object strip; the rest unknown
    gens = lambda: [torch.Generator().manual_seed(s) for s in (3, 4)]  # noqa: E731
    extras: dict = {}
    predict_labels(model, inp, steps=5, generator=gens(), extras=extras)
    calls = []
    model.main_net.register_forward_hook(lambda *_: calls.append(1))
    belief = first_step_belief(model, inp, steps=5, generator=gens())
    torch.testing.assert_close(belief, extras["label_probs"])
    assert len(calls) == 1  # one step of the five, not the chain


def test_step_beliefs_are_the_full_runs_beliefs_at_those_steps():
    from plmd_cli.diffusion.sample import label_probabilities, sample_chains, step_beliefs

    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10, head="categorical"), PAL).eval()
    inp = torch.full((2, 16, 16), UNKNOWN, dtype=torch.long)
    inp[:, :6] = CATEGORY_BASE
    gens = lambda: [torch.Generator().manual_seed(s) for s in (3, 4)]  # noqa: E731
    extras: dict = {"per_step": []}
    with torch.inference_mode():
        sample_chains(model, model.codec.main(inp), model.codec.guide(inp), 5, "sde", gens(), extras=extras)
    assert len(extras["per_step"]) == 5
    calls = []
    model.main_net.register_forward_hook(lambda *_: calls.append(1))
    first, third = step_beliefs(model, inp, (0, 2), steps=5, generator=gens())
    assert len(calls) == 3  # the chain up to step 2, not all five steps
    torch.testing.assert_close(first, label_probabilities(model, *extras["per_step"][0]))
    torch.testing.assert_close(third, label_probabilities(model, *extras["per_step"][2]))
    assert not torch.allclose(first, third)  # the chain moved: a later step is another belief
    with pytest.raises(ValueError, match="outside the chain's 5 steps"):
        step_beliefs(model, inp, (5,), steps=5, generator=gens())
