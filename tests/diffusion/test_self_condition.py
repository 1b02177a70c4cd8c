"""Self-conditioning (each reverse step sees the net's previous x0 estimate) and --init-from."""

import json

import numpy as np
import pytest
import torch

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.checkpoint import load_checkpoint, read_checkpoint_config, semantic_trained, training_budget
from plmd_cli.diffusion.complete import Completer
from plmd_cli.diffusion.model import ModelConfig, PlmdModel
from plmd_cli.diffusion.sample import sample_chains
from plmd_cli.diffusion.train import TrainConfig, ml_loss, train
from plmd_cli.labelmap import UNKNOWN, load_palette

torch.set_num_threads(1)


def _cfg(data, out, **kw):
    base = dict(arch="tiny", T=20, batch_size=2, ckpt_every=10**6, val_every=10**6, val_steps=4, head="categorical")
    base.update(kw)
    return TrainConfig.from_flat(data=str(data), out=str(out), **base)


def _record_self_cond(net) -> list:
    """The self_cond argument of every call of `net`'s UNet."""
    seen = []
    net.unet.register_forward_pre_hook(lambda _m, args, kwargs: seen.append(args[4] if len(args) > 4 else kwargs.get("self_cond")),
                                       with_kwargs=True)
    return seen


def _model(**kw):
    torch.manual_seed(0)
    return PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10, head="categorical", self_condition=True, **kw),
                     load_palette("plmd")).eval()


def test_sampler_hands_each_step_the_previous_class_probabilities():
    model = _model()
    seen = _record_self_cond(model.main_net)
    logits = []
    model.main_net.register_forward_hook(lambda _m, _a, out: logits.append(out[1]) if isinstance(out, tuple) else None)
    mu = torch.ones(1, 3, 16, 16)
    sample_chains(model, mu, mu, steps=3, generator=torch.Generator().manual_seed(0))
    assert len(seen) == 3 and seen[0] is None
    for prev, given in zip(logits, seen[1:]):
        torch.testing.assert_close(given, prev.softmax(1))


def test_training_pass_learns_from_a_gradient_free_first_estimate():
    model = _model(variant="no-obstacle")
    net = model.main_net
    seen = _record_self_cond(net)
    codec = model.codec
    labels = torch.randint(0, load_palette("plmd").n + 3, (2, 16, 16))
    x0, mu = codec.main(labels), codec.main(torch.full_like(labels, UNKNOWN))
    head = {"colors": codec.candidates["semantic"][0], "classes": codec.classes(labels, "semantic"),
            "unknown": torch.ones(2, 16, 16, dtype=torch.bool), "ce_weight": 1.0}
    loss = ml_loss(model.sde, net, x0, mu, torch.tensor([5, 10]), torch.randn(2, 3, 16, 16), head=head, self_cond=True)
    loss.backward()
    assert seen[0] is None and seen[1] is not None and not seen[1].requires_grad
    torch.testing.assert_close(seen[1].sum(1), torch.ones(2, 16, 16))  # class probabilities
    assert net.unet.inp.weight.grad[:, 6:].abs().sum() > 0  # the new input channels learn


def test_init_from_starts_exactly_where_the_source_was_and_keeps_training(tiny_dataset, tmp_path):
    src, dst = tmp_path / "src", tmp_path / "dst"
    train(_cfg(tiny_dataset, src, steps=3))
    # lr 0: the fine-tune run changes nothing, so it must compute what the source computes.
    train(_cfg(tiny_dataset, dst, stage="semantic", steps=1, lr=0.0, self_condition=True, init_from=str(src)))
    a, _ = load_checkpoint(src)
    b, cfg = load_checkpoint(dst)
    assert cfg["model"]["self_condition"] and b.main_net.unet.inp.in_channels == a.main_net.unet.inp.in_channels + 16
    assert cfg["training"]["init_from"]["steps"] == {"obstacle": 3, "semantic": 3}
    # The kept obstacle record is the source's: its 3 steps count once.
    assert training_budget(cfg)[0] == {"obstacle": 3, "semantic": 4}
    g = torch.Generator().manual_seed(1)
    xt, mu, guide = (torch.rand(2, 3, 16, 16, generator=g) for _ in range(3))
    probs = torch.rand(2, 16, 16, 16, generator=g).softmax(1)
    with torch.no_grad():
        _, la = a.main_net(xt, mu, 7, guide, with_logits=True)
        _, lb = b.main_net(xt, mu, 7, guide, with_logits=True, self_cond=probs)
    torch.testing.assert_close(la, lb)
    for k, v in a.guide_net.state_dict().items():  # the untrained stage: the source's, padded
        w = b.guide_net.state_dict()[k]
        assert torch.equal(v, w[:, : v.shape[1]]) and not w[:, v.shape[1]:].any() if k == "unet.inp.weight" else torch.equal(v, w), k
    # An obstacle-only fine-tune, then the semantic stage by --resume: it trains from step 0.
    ft = tmp_path / "ft"
    train(_cfg(tiny_dataset, ft, stage="obstacle", steps=2, self_condition=True, init_from=str(src)))
    assert "semantic" not in json.loads((ft / "config.json").read_text())["training"]["stages"]
    # ... which keeps the source's trained semantic network, so `plmd complete` does not warn of an
    # untrained one; a fine-tune of that fine-tune still knows it.
    assert semantic_trained(read_checkpoint_config(ft)) and "semantic: inherited from" in (ft / "MODEL_CARD.md").read_text()
    ft2 = tmp_path / "ft2"
    train(_cfg(tiny_dataset, ft2, stage="obstacle", steps=1, self_condition=True, init_from=str(ft)))
    # ... and the whole budget behind its weights: the source's 3 + 3, then 2 obstacle steps, then 1.
    assert read_checkpoint_config(ft2)["training"]["init_from"]["steps"] == {"obstacle": 5, "semantic": 3}
    assert training_budget(read_checkpoint_config(ft2))[0] == {"obstacle": 6, "semantic": 3}
    assert semantic_trained(read_checkpoint_config(ft2))
    obstacle_only = tmp_path / "obstacle-only"
    train(_cfg(tiny_dataset, obstacle_only, stage="obstacle", steps=1))
    assert not semantic_trained(read_checkpoint_config(obstacle_only))
    train(_cfg(tiny_dataset, ft, stage="semantic", steps=2, self_condition=True, init_from=str(src), resume=True))
    stages = json.loads((ft / "config.json").read_text())["training"]["stages"]
    assert stages["obstacle"]["steps_done"] == 2 and stages["semantic"]["steps_done"] == 2
    inp = LabelMapPairs(tiny_dataset).labels(0)[1]
    pred = Completer.load(ft).complete_labels(inp, steps=4)
    assert pred.shape == inp.shape and np.array_equal(pred[inp != UNKNOWN], inp[inp != UNKNOWN])


def test_init_from_refuses_a_different_model(tiny_dataset, tmp_path):
    src = tmp_path / "src"
    train(_cfg(tiny_dataset, src, stage="obstacle", steps=1))
    with pytest.raises(PlmdError, match=r"different model configuration \(T\)"):
        train(_cfg(tiny_dataset, tmp_path / "dst", steps=1, T=30, init_from=str(src)))


def test_cli_init_from_a_missing_folder_is_one_sentence(cli, tiny_dataset, tmp_path):
    r = cli("train", "--data", str(tiny_dataset), "--out", str(tmp_path / "o"), "--arch", "tiny",
            "--steps", "1", "--init-from", str(tmp_path / "nowhere"))
    assert r.code != 0 and "nowhere" in r.err + r.out


@pytest.mark.parametrize("share", [0.25, 0.5])
def test_late_end_sampling_puts_its_share_of_t_at_T_and_leaves_late_unchanged(tiny_dataset, share):
    from plmd_cli.diffusion.train import Dist, draw_batch

    ds = LabelMapPairs(tiny_dataset)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=20), load_palette("plmd"))
    dist = Dist(0, 1, torch.device("cpu"))
    draws = {}
    for mode in ("late", "late-end"):
        cfg = _cfg(tiny_dataset, "unused", t_sampling=mode, batch_size=64, end_share=share)
        draws[mode] = torch.cat([draw_batch(ds, model, cfg, "obstacle", k, dist).t for k in range(40)])
    late, end = draws["late"], draws["late-end"]
    assert abs((late == 20).float().mean() - 39 / 400) < 0.03  # P(t = T) = 1 - (19/20)^2 under "late"
    assert abs((end == 20).float().mean() - (share + (1 - share) * 39 / 400)) < 0.03
    kept = end != 20
    assert torch.equal(end[kept], late[kept])  # the same draws where the end did not take over


def test_cli_end_share_out_of_range_is_one_sentence(cli, tiny_dataset, tmp_path):
    r = cli("train", "--data", str(tiny_dataset), "--out", str(tmp_path / "o"), "--arch", "tiny",
            "--steps", "1", "--t-sampling", "late-end", "--end-share", "0")
    assert r.code != 0 and "--end-share" in r.err + r.out and "Traceback" not in r.err + r.out


def test_an_image_head_is_self_conditioned_on_its_x0_image():
    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10, self_condition=True), load_palette("plmd")).eval()
    assert model.main_net.unet.inp.in_channels == 9  # x_t - mu, mu and the previous x0 image
    seen = _record_self_cond(model.guide_net)
    mu = torch.ones(2, 3, 16, 16)
    sample_chains(model, mu, mu, steps=3, generator=torch.Generator().manual_seed(0))
    assert seen[0] is None and all(s.shape == (2, 3, 16, 16) and 0 <= s.min() and s.max() <= 1 for s in seen[1:])
