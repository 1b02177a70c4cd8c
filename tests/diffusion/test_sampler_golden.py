"""Golden numbers of full sampling loops (diffusers-style): a fixed tiny model, a fixed map and
fixed generators must give these exact chain outputs. Any change to the schedule, the step maths,
the lockstep order, the noise draws or the network wiring moves them; a deliberate change
regenerates them (and says so in its commit)."""

import pytest
import torch

from plmd_cli.diffusion.model import ModelConfig, PlmdModel
from plmd_cli.diffusion.sample import sample_chains
from plmd_cli.labelmap import CATEGORY_BASE, FREE, OBSTACLE, load_palette

torch.set_num_threads(1)


def _chains(sampler: str, steps: int | None):
    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(arch="tiny", resolution=16, T=10), load_palette("plmd")).eval()
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():  # weights away from the zero-initialised identity path, so every layer matters
        for p in model.parameters():
            p.copy_(0.1 * torch.randn(p.shape, generator=g))
    labels = torch.zeros((2, 16, 16), dtype=torch.long)
    labels[:, :, :8] = FREE
    labels[:, 2:6, 2:5] = OBSTACLE
    labels[1, 9:12, 3:6] = CATEGORY_BASE + 5
    x, c = sample_chains(model, model.codec.main(labels), model.codec.guide(labels), steps, sampler,
                         [torch.Generator().manual_seed(k) for k in range(2)])
    return x.double(), c.double()


@pytest.mark.parametrize("sampler, steps, x_sum, c_sum, x_pixel", [
    ("sde", None, 1450.6453938484192, 1385.903513431549, [1.0, 0.9172862768173218, 0.9005237817764282]),
    ("ode", 4, 1446.0948605537415, 1386.5429712831974, [1.0, 0.9007661938667297, 0.9004372358322144]),
])
def test_full_sampling_loop_reproduces_its_golden_numbers(sampler, steps, x_sum, c_sum, x_pixel):
    x, c = _chains(sampler, steps)
    assert x.sum().item() == pytest.approx(x_sum, abs=1e-3)
    assert c.sum().item() == pytest.approx(c_sum, abs=1e-3)
    assert x[1, :, 10, 12].tolist() == pytest.approx(x_pixel, abs=1e-5)
