"""Training: a tiny model overfits one map; exact resume; checkpoint round trip; DDP == 1 process."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from plmd_cli.core.errors import PlmdError
from plmd_cli.data.synthetic import SyntheticConfig, write_dataset
from plmd_cli.data.torch_dataset import LabelMapPairs
from plmd_cli.diffusion.checkpoint import load_checkpoint
from plmd_cli.diffusion.complete import Completer
from plmd_cli.diffusion.sde import MeanRevertingSDE
from plmd_cli.diffusion.train import TrainConfig, learning_rate, ml_loss, train
from plmd_cli.labelmap import UNKNOWN, labels_to_rgb

torch.set_num_threads(1)


def _cfg(data, out, **kw):
    base = dict(arch="tiny", T=20, batch_size=2, ckpt_every=10**6, val_every=10**6, val_steps=4)
    base.update(kw)
    return TrainConfig.from_flat(data=str(data), out=str(out), **base)


def _unknown_psnr(pred, inp, target, palette):
    m = inp == UNKNOWN
    a = labels_to_rgb(pred, palette)[m].astype(float) / 255
    b = labels_to_rgb(target, palette)[m].astype(float) / 255
    return 10 * np.log10(1 / max(((a - b) ** 2).mean(), 1e-10))


@pytest.mark.parametrize("norm", ["l2", "l1"])
@pytest.mark.parametrize("t", [1, 50, 100])
def test_objective_is_zero_for_the_true_noise_and_reads_as_an_x0_error(norm, t):
    """The reverse step the loss compares is the sampler's posterior step, so the exact noise costs
    nothing at any t (IR-SDE's Euler step missed x*_{t-1} by 0.47 x0 units at t = T), and with the
    x0 weighting a constant x0 error e costs e (l1) or e^2 (l2) at every t."""
    sde = MeanRevertingSDE(T=100)
    g = torch.Generator().manual_seed(0)
    x0 = torch.rand((2, 3, 8, 8), generator=g)
    mu = torch.ones_like(x0)
    noise = torch.randn(x0.shape, generator=g)
    tt = torch.full((2,), t)

    def denoiser(shift):
        return lambda xt, mu_, t_: sde.noise_from_state(xt, x0 + shift, mu_, t_)

    assert ml_loss(sde, denoiser(0.0), x0, mu, tt, noise, norm=norm).item() < 1e-4  # float32 round trip
    expected = 0.1 if norm == "l1" else 0.01
    assert ml_loss(sde, denoiser(0.1), x0, mu, tt, noise, norm=norm).item() == pytest.approx(expected, rel=1e-3)


def test_tiny_plmd_overfits_one_map(tmp_path):
    """Unknown-region PSNR of the completion must rise from ~8 dB (input as is) to above 13 dB."""
    data = write_dataset(tmp_path / "one", scenes=1, pairs_per_scene=1, cfg=SyntheticConfig(resolution=16),
                         val_fraction=0, seed=3)
    train(_cfg(data, tmp_path / "ck", T=100, steps=120, lr=3e-3, ema_decay=0.9, augment=False))
    ds = LabelMapPairs(data)
    target, inp = ds.labels(0)
    before = _unknown_psnr(inp, inp, target, ds.palette)
    pred = Completer.load(tmp_path / "ck").complete_labels(inp, steps=20, sampler="ode")
    after = _unknown_psnr(pred, inp, target, ds.palette)
    assert before < 10
    assert after > 13, (before, after)


def test_exact_resume_and_checkpoint_contents(tiny_dataset, tmp_path):
    straight = tmp_path / "straight"
    split = tmp_path / "split"
    train(_cfg(tiny_dataset, straight, stage="obstacle", steps=4, val_every=2))
    train(_cfg(tiny_dataset, split, stage="obstacle", steps=2, val_every=2))
    train(_cfg(tiny_dataset, split, stage="obstacle", steps=4, val_every=2, resume=True))
    a, b = load_file(str(straight / "model.safetensors")), load_file(str(split / "model.safetensors"))
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0, msg=k)
    sa = torch.load(straight / "train_state.pt", weights_only=True)
    sb = torch.load(split / "train_state.pt", weights_only=True)
    for k in sa["net"]:
        assert torch.equal(sa["net"][k], sb["net"][k]), k
    cfg = json.loads((straight / "config.json").read_text())
    assert cfg["format"] == "plmd-checkpoint" and cfg["variant"] == "plmd"
    assert cfg["sde"] == {"T": 20, "max_sigma": 30 / 255, "schedule": "cosine", "eps": 0.005}
    assert cfg["palette"] == "plmd" and len(cfg["palette_sha256"]) == 64
    assert cfg["resolution"] == 16 and cfg["architecture"]["main"]["guide_channels"] == 3
    hist = cfg["training"]["stages"]["obstacle"]["history"]
    assert [h["step"] for h in hist] == [2, 4] and all(np.isfinite(h["val_psnr"]) for h in hist)
    # Round trip: the loaded model holds exactly the saved EMA weights.
    model, _ = load_checkpoint(straight)
    for k, v in model.guide_net.state_dict().items():
        assert torch.equal(v, a[f"guide.{k}"])


def test_cosine_lr_decay_anneals_to_zero_and_resumes_on_the_same_curve(tiny_dataset, tmp_path):
    cfg = _cfg(tiny_dataset, tmp_path / "x", stage="obstacle", steps=4, lr=1e-3, lr_decay="cosine")
    assert [learning_rate(cfg, s) for s in range(4)] == pytest.approx([1e-3, 0.8536e-3, 0.5e-3, 0.1464e-3], rel=1e-3)
    assert learning_rate(_cfg(tiny_dataset, tmp_path / "x", lr=1e-3), 3) == 1e-3  # constant by default
    with pytest.raises(PlmdError, match="lr-decay"):
        _cfg(tiny_dataset, tmp_path / "x", lr_decay="step").validate()
    runs = {}
    for name, kw in {"straight": {}, "constant": {"lr_decay": "constant"}}.items():
        train(_cfg(tiny_dataset, tmp_path / name, **{**dict(stage="obstacle", steps=4, lr=1e-3, lr_decay="cosine"), **kw}))
        runs[name] = load_file(str(tmp_path / name / "model.safetensors"))
    # An interrupted run (stopped after its step-2 checkpoint) resumed with the same settings.
    split = dict(stage="obstacle", steps=4, lr=1e-3, lr_decay="cosine", ckpt_every=2)

    def stop_at_two(stage, done, total, status):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(_cfg(tiny_dataset, tmp_path / "split", **split), stop_at_two)
    train(_cfg(tiny_dataset, tmp_path / "split", **split, resume=True))
    split = load_file(str(tmp_path / "split" / "model.safetensors"))
    for k in runs["straight"]:
        torch.testing.assert_close(split[k], runs["straight"][k], rtol=0, atol=0, msg=k)
    assert any(not torch.equal(runs["straight"][k], runs["constant"][k]) for k in runs["straight"])


def test_semantic_stage_needs_a_trained_obstacle_network(tiny_dataset, tmp_path):
    with pytest.raises(PlmdError, match="obstacle"):
        train(_cfg(tiny_dataset, tmp_path / "ck", stage="semantic", steps=1))


def test_stage_two_freezes_the_obstacle_network(tiny_dataset, tmp_path):
    out = tmp_path / "ck"
    train(_cfg(tiny_dataset, out, stage="obstacle", steps=2))
    before = load_file(str(out / "model.safetensors"))
    train(_cfg(tiny_dataset, out, stage="semantic", steps=2))
    after = load_file(str(out / "model.safetensors"))
    for k in before:
        same = torch.equal(before[k], after[k])
        assert same if k.startswith("guide.") else True, k
    assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith("main."))
    stages = json.loads((out / "config.json").read_text())["training"]["stages"]
    assert stages["obstacle"]["done"] and stages["semantic"]["done"]


DDP_SCRIPT = textwrap.dedent('''
    import os, sys, torch, torch.multiprocessing as mp
    from safetensors.torch import save_file

    def worker(rank, data, out, port):
        os.environ.update(RANK=str(rank), WORLD_SIZE="2", MASTER_ADDR="127.0.0.1", MASTER_PORT=port)
        torch.set_num_threads(1)
        from plmd_cli.diffusion import train as tr
        captured = {}
        real = tr._train_stage
        def spy(cfg, dist, ds, val, model, ema_model, stage, summary, start, cb):
            real(cfg, dist, ds, val, model, ema_model, stage, summary, start, cb)
            captured.update({k: v.detach().contiguous().clone() for k, v in model.guide_net.state_dict().items()})
        tr._train_stage = spy
        tr.train(tr.TrainConfig.from_flat(data=data, out=out, arch="tiny", T=20, stage="obstacle", steps=3, batch_size=4, precision="fp32",
                                ckpt_every=10**6, val_every=10**6, device="cpu"))
        save_file(captured, os.path.join(out, f"rank{rank}.safetensors"))
        torch.distributed.destroy_process_group()

    if __name__ == "__main__":
        mp.spawn(worker, args=(sys.argv[1], sys.argv[2], sys.argv[3]), nprocs=2)
''')


def test_ddp_two_ranks_match_each_other_and_single_process(tiny_dataset, tmp_path):
    script = tmp_path / "ddp.py"
    script.write_text(DDP_SCRIPT)
    out = tmp_path / "ddp"
    out.mkdir()
    port = str(29500 + np.random.default_rng().integers(0, 2000))
    proc = subprocess.run([sys.executable, str(script), str(tiny_dataset), str(out), port],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0, r1 = load_file(str(out / "rank0.safetensors")), load_file(str(out / "rank1.safetensors"))
    single_out = tmp_path / "single"
    train(_cfg(tiny_dataset, single_out, stage="obstacle", steps=3, batch_size=4, precision="fp32"))  # bf16 sums in another order per rank
    single = torch.load(single_out / "train_state.pt", weights_only=True)["net"]
    for k in r0:
        assert torch.equal(r0[k], r1[k]), k  # ranks identical
        torch.testing.assert_close(r0[k], single[k], rtol=1e-5, atol=1e-6, msg=k)  # == one process
    assert any(not torch.equal(r0[k], torch.zeros_like(r0[k])) for k in r0)


def test_nan_guard_skips_bad_steps_then_stops_with_a_clear_error(tiny_dataset, tmp_path):
    # An absurd learning rate blows the weights up after one step; every later step is non-finite.
    with pytest.raises(PlmdError, match="diverged"):
        train(_cfg(tiny_dataset, tmp_path / "ck", stage="obstacle", steps=50, lr=1e30, max_bad_steps=3))
    assert not (tmp_path / "ck" / "config.json").exists()  # nothing half-trusted was written


@pytest.mark.parametrize("variant,fusion", [("plmd", "cnn"), ("plmd", "attention"), ("ir-sde", "spade"),
                                            ("no-obstacle", "spade"), ("strdiffusion", "spade")])
def test_every_variant_and_fusion_trains_and_completes(tiny_dataset, tmp_path, variant, fusion):
    out = tmp_path / "ck"
    summary = train(_cfg(tiny_dataset, out, variant=variant, fusion=fusion, steps=2, val_every=2))
    assert all(s["done"] for s in summary["stages"].values())
    assert set(summary["stages"]) == ({"semantic"} if variant in ("ir-sde", "no-obstacle") else {"obstacle", "semantic"})
    completer = Completer.load(out)
    assert completer.variant == variant
    inp = LabelMapPairs(tiny_dataset, split="val").labels(0)[1]
    pred = completer.complete_labels(inp, steps=3)
    np.testing.assert_array_equal(pred[inp != UNKNOWN], inp[inp != UNKNOWN])


def test_validation_pairs_are_spread_over_the_split():
    from plmd_cli.diffusion.train import spread_indices

    assert spread_indices(10, 4) == [0, 3, 6, 9]  # not the first four snapshots of one episode
    assert spread_indices(3, 16) == [0, 1, 2]
    assert spread_indices(456, 16)[-1] == 455 and len(spread_indices(456, 16)) == 16
