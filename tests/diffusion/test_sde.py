"""The mean-reverting SDE against simulation and its own identities (float64, scalar states)."""

import math

import pytest
import torch

from plmd_cli.diffusion.sde import MeanRevertingSDE

torch.set_num_threads(1)


@pytest.mark.parametrize("schedule", ["cosine", "linear", "constant"])
def test_schedule_shapes_and_terminal_decay(schedule):
    sde = MeanRevertingSDE(T=100, schedule=schedule)
    for table in (sde.thetas, sde.sigmas, sde.sigma_bars, sde.thetas_cumsum):
        assert table.shape == (101,) and table.dtype == torch.float64
    assert sde.thetas_cumsum[0] == 0
    assert math.exp(-sde.thetas_cumsum[-1].item() * sde.dt) == pytest.approx(0.005, rel=1e-9)
    # sigma_t^2 = 2 lambda^2 theta_t and the stationary std is lambda.
    torch.testing.assert_close(sde.sigmas**2, 2 * sde.max_sigma**2 * sde.thetas)
    assert sde.sigma_bars[-1].item() == pytest.approx(sde.max_sigma * math.sqrt(1 - 0.005**2))


def test_closed_form_marginals_match_monte_carlo_of_forward_sde():
    torch.manual_seed(0)
    sde = MeanRevertingSDE(T=50, max_sigma=0.3)
    x0, mu, n, sub = 0.9, -0.4, 40000, 20
    x = torch.full((n,), x0, dtype=torch.float64)
    h = sde.dt / sub
    checked = 0
    for t in range(1, sde.T + 1):
        theta, sigma = sde.thetas[t].item(), sde.sigmas[t].item()
        for _ in range(sub):  # fine Euler-Maruyama with theta_t constant over step t
            x = x + theta * (mu - x) * h + sigma * math.sqrt(h) * torch.randn(n, dtype=torch.float64)
        if t in (5, 20, 50):
            mean = sde.marginal_mean(torch.tensor(x0), torch.tensor(mu), t).item()
            std = sde.marginal_std(t).item()
            assert x.mean().item() == pytest.approx(mean, abs=4 * std / math.sqrt(n) + 2e-3)
            assert x.std().item() == pytest.approx(std, rel=0.02)
            checked += 1
    assert checked == 3


def test_sample_xt_batched_t_broadcasts_per_item():
    sde = MeanRevertingSDE(T=100)
    x0 = torch.rand(3, 2, 4, 4, dtype=torch.float64)
    mu = torch.rand(3, 2, 4, 4, dtype=torch.float64)
    noise = torch.randn_like(x0)
    t = torch.tensor([1, 50, 100])
    batched = sde.sample_xt(x0, mu, t, noise)
    for i in range(3):
        single = sde.sample_xt(x0[i : i + 1], mu[i : i + 1], int(t[i]), noise[i : i + 1])
        torch.testing.assert_close(batched[i : i + 1], single)
    torch.testing.assert_close(sde.noise_from_state(batched, x0, mu, t), noise)


def test_optimal_reverse_state_is_the_posterior_mean():
    """Regress x_{t-1} on x_t over exact joint samples; the fit must equal the closed form."""
    torch.manual_seed(1)
    sde = MeanRevertingSDE(T=100)
    x0, mu, n = 0.8, 0.2, 400000
    for t in (2, 30, 90):
        m_prev = sde.marginal_mean(torch.tensor(x0), torch.tensor(mu), t - 1).item()
        s_prev = sde.marginal_std(t - 1).item()
        x_prev = m_prev + s_prev * torch.randn(n, dtype=torch.float64)
        a = math.exp(-sde.thetas[t].item() * sde.dt)  # exact OU transition over one step
        x_t = mu + (x_prev - mu) * a + sde.max_sigma * math.sqrt(1 - a * a) * torch.randn(n, dtype=torch.float64)
        design = torch.stack([torch.ones(n, dtype=torch.float64), x_t], 1)
        coef = torch.linalg.lstsq(design, x_prev[:, None]).solution[:, 0]
        probe = torch.tensor([x_t.mean() - x_t.std(), x_t.mean() + x_t.std()], dtype=torch.float64)
        fitted = coef[0] + coef[1] * probe
        closed = sde.optimal_reverse_state(probe, torch.full_like(probe, x0), torch.full_like(probe, mu), t)
        torch.testing.assert_close(fitted, closed, atol=3e-3 * sde.max_sigma + 1e-4, rtol=0)


def test_optimal_reverse_state_at_t1_is_x0():
    sde = MeanRevertingSDE()
    xt, x0, mu = (torch.rand(2, 3, 5, 5, dtype=torch.float64) for _ in range(3))
    torch.testing.assert_close(sde.optimal_reverse_state(xt, x0, mu, 1), x0)
    torch.testing.assert_close(sde.optimal_reverse_state(xt, x0, mu, torch.tensor([1, 1])), x0)


# IR-SDE's Euler-Maruyama discretisations of the reverse SDE and ODE (paper eq. 2, DESIGN.md 4).
# plmd's sampler takes the exact posterior step instead (sde.strided_step); these stay here as the
# reference maths the schedule is checked against.
def reverse_sde_step(sde, x, score, t, mu, noise=None):
    theta, sigma = sde.thetas[t].item(), sde.sigmas[t].item()
    x = x - (theta * (mu - x) - sigma**2 * score) * sde.dt
    return x if noise is None else x - sigma * math.sqrt(sde.dt) * noise


def reverse_ode_step(sde, x, score, t, mu):
    theta, sigma = sde.thetas[t].item(), sde.sigmas[t].item()
    return x - (theta * (mu - x) - 0.5 * sigma**2 * score) * sde.dt


def _true_score(sde, x, x0, mu, t):
    """Score of the marginal p_t(x | x0) for a single data point x0."""
    return -(x - sde.marginal_mean(x0, mu, t)) / sde.marginal_std(t) ** 2


def _ode_error(T):
    torch.manual_seed(2)
    sde = MeanRevertingSDE(T=T)
    x0 = torch.rand(4, 3, 8, 8, dtype=torch.float64)
    mu = torch.where(torch.rand_like(x0) < 0.5, x0, torch.ones_like(x0))
    x = mu + sde.max_sigma * torch.randn_like(x0)
    for t in range(T, 0, -1):
        x = reverse_ode_step(sde, x, _true_score(sde, x, x0, mu, t), t, mu)
    return (x - x0).abs().max().item()


def test_reverse_ode_with_true_score_returns_x0():
    # Euler discretisation error only: small at T = 100 and shrinking as T grows.
    errors = [_ode_error(T) for T in (25, 100, 400)]
    assert errors[1] < 0.01
    assert errors[2] < errors[1] < errors[0]


def test_reverse_sde_with_true_score_returns_x0_and_noise_free_step_is_mean():
    torch.manual_seed(3)
    sde = MeanRevertingSDE(T=100)
    x0 = torch.rand(2, 3, 8, 8, dtype=torch.float64)
    mu = torch.ones_like(x0)
    x = mu + sde.max_sigma * torch.randn_like(x0)
    for t in range(100, 0, -1):
        score = _true_score(sde, x, x0, mu, t)
        z = torch.randn_like(x)
        stepped = reverse_sde_step(sde, x, score, t, mu, z)
        mean = reverse_sde_step(sde, x, score, t, mu)
        torch.testing.assert_close(stepped - mean, -sde.sigmas[t].item() * math.sqrt(sde.dt) * z)
        x = stepped
    assert (x - x0).abs().max().item() < 0.02


def test_noise_is_the_scaled_score_and_strided_jump_with_true_noise_is_exact():
    sde = MeanRevertingSDE(T=100)
    x0 = torch.rand(2, 3, 4, 4, dtype=torch.float64)
    mu = torch.ones_like(x0)
    noise = torch.randn_like(x0)
    xt = sde.sample_xt(x0, mu, 80, noise)
    # score = -noise / sigma_bar_t (the network predicts the noise of x_t).
    torch.testing.assert_close(-noise / sde.marginal_std(80), _true_score(sde, xt, x0, mu, 80))
    # With the exact noise, the deterministic jump lands on the same noise path at s, and at 0 on x0.
    torch.testing.assert_close(sde.strided_step(xt, noise, 80, 40, mu), sde.sample_xt(x0, mu, 40, noise))
    torch.testing.assert_close(sde.strided_step(xt, noise, 80, 0, mu), x0)
    torch.testing.assert_close(sde.strided_step(xt, noise, 80, 0, mu, torch.randn_like(x0)), x0)
