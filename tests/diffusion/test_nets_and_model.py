"""Networks (shapes, fusion identity at init, guide sensitivity) and the variant codecs."""

import numpy as np
import pytest
import torch

from plmd_cli.data.synthetic import SyntheticConfig, synthetic_pair
from plmd_cli.diffusion.model import VARIANTS, Codec, ModelConfig, PlmdModel
from plmd_cli.diffusion.nets import FUSIONS, NetConfig, UNet
from plmd_cli.labelmap import (
    CATEGORY_BASE,
    UNKNOWN,
    labels_to_rgb,
    load_palette,
    obstacle_rgb,
    semantic_rgb,
)

torch.set_num_threads(1)
PAL = load_palette("plmd")


@pytest.mark.parametrize("fusion", FUSIONS)
def test_guided_unet_is_the_plain_unet_at_init_and_then_uses_the_guide(fusion):
    torch.manual_seed(0)
    cfg = NetConfig(in_channels=3, base=8, mults=(1, 2), guide_channels=3, fusion=fusion, fusion_hidden=8)
    net = UNet(cfg)
    x, mu = torch.rand(2, 3, 16, 16), torch.rand(2, 3, 16, 16)
    g1, g2 = torch.rand(2, 3, 16, 16), torch.rand(2, 3, 16, 16)
    t = torch.tensor([3, 7])
    # Zero-initialised residual fusion: a fresh block ignores the guide.
    torch.testing.assert_close(net(x, mu, t, g1), net(x, mu, t, g2))
    for block in net.fusions:
        for p in block.parameters():
            torch.nn.init.normal_(p, std=0.3)
    for block in net.up_blocks[0]:
        torch.nn.init.normal_(block.conv2.weight, std=0.3)
    out = net(x, mu, t, g1)
    assert out.shape == (2, 3, 16, 16)
    assert (out - net(x, mu, t, g2)).abs().max() > 1e-4


def test_unet_rejects_sizes_it_cannot_downsample():
    net = UNet(NetConfig(base=8, mults=(1, 2, 2)))
    with pytest.raises(ValueError):
        net(torch.rand(1, 3, 18, 18), torch.rand(1, 3, 18, 18), 1)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_codec_images_decode_back_to_labels(variant):
    target, _ = synthetic_pair(np.random.default_rng(1), PAL, SyntheticConfig(resolution=32))
    codec = Codec(PAL, VARIANTS[variant])
    labels = torch.from_numpy(target.astype(np.int64))[None]
    main, guide = codec.main(labels), codec.guide(labels)
    decoded = codec.decode(main + 0.04 * torch.randn_like(main), None if guide is None else guide + 0.04 * torch.randn_like(guide))[0].numpy()
    if variant == "no-obstacle":  # semantic only: categories survive, the rest is unknown
        expect = np.where(target >= CATEGORY_BASE, target, UNKNOWN)
    else:
        expect = target
    np.testing.assert_array_equal(decoded, expect)


def test_codec_images_are_the_labelmap_visual_maps():
    target, _ = synthetic_pair(np.random.default_rng(2), PAL, SyntheticConfig(resolution=16))
    codec = Codec(PAL, VARIANTS["plmd"])
    labels = torch.from_numpy(target.astype(np.int64))[None]
    as_uint8 = lambda img: (img[0].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)  # noqa: E731
    np.testing.assert_array_equal(as_uint8(codec.main(labels)), semantic_rgb(target, PAL))
    np.testing.assert_array_equal(as_uint8(codec.guide(labels)), obstacle_rgb(target, PAL))
    np.testing.assert_array_equal(as_uint8(codec.image(labels, "combined")), labels_to_rgb(target, PAL))


def test_variants_build_the_right_networks():
    for variant, spec in VARIANTS.items():
        model = PlmdModel(ModelConfig(variant=variant, arch="tiny", resolution=16), PAL)
        assert model.has_guide == (spec.guide is not None)
        assert model.main_net.unet.cfg.guide_channels == (0 if spec.guide is None else (1 if spec.guide == "gray" else 3))
