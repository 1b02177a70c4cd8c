"""The sampler draws from the prior when a denoiser knows nothing but the prior.

Every unknown cell of a label map has a multimodal prior (outside the house, free, obstacle). If
the denoiser returns the exact posterior mean E[x0 | x_t] (what the L2 objective trains it
towards), the chain must end on each class about as often as the prior says, with the full and
with a strided schedule.
"""

import pytest
import torch

from plmd_cli.diffusion.sample import sample_guide_chain
from plmd_cli.diffusion.sde import MeanRevertingSDE

torch.set_num_threads(1)

WHITE, FREE = 1.0, 200 / 255  # unknown and free in the default palette's obstacle map
P_FREE = 0.4


def _posterior_weight_free(sde, xt, mu, t):
    """p(x0 = FREE | x_t) for the two-point prior, from the Gaussian marginals of both classes."""
    std = sde.marginal_std(t).item()
    logp = []
    for value, prior in ((FREE, P_FREE), (WHITE, 1 - P_FREE)):
        mean = sde.marginal_mean(torch.full_like(xt, value), mu, t)
        logp.append(torch.log(torch.tensor(prior)) - 0.5 * ((xt - mean) / std) ** 2)
    return torch.softmax(torch.stack(logp), 0)[0]


class _OracleDenoiser:
    """Returns the noise implied by E[x0 | x_t]."""

    def __init__(self, sde):
        self.sde = sde

    def __call__(self, xt, mu, t):
        w = _posterior_weight_free(self.sde, xt, mu, t)
        x0_hat = w * FREE + (1 - w) * WHITE
        return self.sde.noise_from_state(xt, x0_hat, mu, t)


class _Model:
    def __init__(self):
        self.sde = MeanRevertingSDE(T=100)
        self.guide_net = _OracleDenoiser(self.sde)


def _fraction_free(model, steps):
    mu = torch.full((1, 1, 80, 80), WHITE, dtype=torch.float64)
    out = sample_guide_chain(model, mu, steps=steps, sampler="sde", generator=torch.Generator().manual_seed(0))
    return ((out - FREE).abs() < (out - WHITE).abs()).double().mean().item()


@pytest.mark.parametrize("steps", [100, 25])
def test_posterior_mean_denoiser_samples_the_prior(steps):
    assert _fraction_free(_Model(), steps) == pytest.approx(P_FREE, abs=0.06)

