"""The mean-reverting SDE of IR-SDE (Luo et al. 2023), which PLMD runs once per network.

Pure maths, no network: forward `dx = theta_t (mu - x) dt + sigma_t dw` with
`sigma_t^2 = 2 lambda^2 theta_t`, so x drifts from the complete map x0 towards the masked map mu
and its noise settles at the stationary std lambda (`max_sigma`). Schedules are discrete, T+1
values indexed 0..T; index 0 is never a step, it only makes `thetas_cumsum[0] == 0`.

`t` is an int or a LongTensor of shape (B,), broadcast over (B, C, H, W) tensors. Schedules are
float64; results are cast to the dtype of the state tensors they act on.
"""

from __future__ import annotations

import math

import torch

from plmd_cli.diffusion.config import SCHEDULES


def _theta_schedule(name: str, T: int) -> torch.Tensor:
    """T+1 theta values in IR-SDE's conventions (their dt rescaling makes the overall scale moot)."""
    if name == "cosine":
        # IR-SDE's cosine schedule: theta_t = 1 - alpha_bar of the improved-DDPM cosine curve,
        # evaluated on T+3 points of which the first and last are dropped.
        n = T + 2
        x = torch.linspace(0, n, n + 1, dtype=torch.float64)
        s = 0.008
        alphas_cumprod = torch.cos(((x / n) + s) / (1 + s) * math.pi * 0.5) ** 2
        alphas_cumprod = alphas_cumprod / alphas_cumprod[0]
        return 1 - alphas_cumprod[1:-1]
    if name == "linear":
        scale = 1000 / (T + 1)
        return torch.linspace(scale * 1e-4, scale * 0.02, T + 1, dtype=torch.float64)
    if name == "constant":
        return torch.ones(T + 1, dtype=torch.float64)
    raise ValueError(f"unknown schedule {name!r}; choose one of {', '.join(SCHEDULES)}")


class MeanRevertingSDE:
    """Discretised mean-reverting SDE with closed-form marginals and IR-SDE's optimal reverse state."""

    def __init__(self, T: int = 100, max_sigma: float = 30 / 255, schedule: str = "cosine", eps: float = 0.005):
        if T < 1:
            raise ValueError("T must be at least 1")
        if not 0 < eps < 1:
            raise ValueError("eps must lie in (0, 1)")
        self.T = int(T)
        self.max_sigma = float(max_sigma)
        self.schedule = schedule
        self.eps = float(eps)
        self.thetas = _theta_schedule(schedule, self.T)
        self.sigmas = torch.sqrt(2 * self.max_sigma**2 * self.thetas)
        # Sum of theta_1..theta_t (index 0 excluded), without dt.
        self.thetas_cumsum = torch.cumsum(self.thetas, 0) - self.thetas[0]
        # dt makes exp(-theta_bar_T) = eps: at t = T almost nothing of x0 is left.
        self.dt = float(-math.log(self.eps) / self.thetas_cumsum[-1].item())
        self._decays = torch.exp(-self.thetas_cumsum * self.dt)
        self.sigma_bars = torch.sqrt(self.max_sigma**2 * (1 - self._decays**2))

    def config(self) -> dict:
        return {"T": self.T, "max_sigma": self.max_sigma, "schedule": self.schedule, "eps": self.eps}

    # -- helpers ---------------------------------------------------------------------------
    def _at(self, table: torch.Tensor, t, like: torch.Tensor) -> torch.Tensor:
        """table[t] shaped to broadcast against `like` (B, ...), in like's dtype and device."""
        if isinstance(t, torch.Tensor) and t.ndim > 0:
            v = table.to(t.device)[t.long()].reshape(-1, *([1] * (like.ndim - 1)))
        else:
            v = table[int(t)]
        return v.to(dtype=like.dtype, device=like.device) if isinstance(v, torch.Tensor) else v

    def _decay(self, t, like: torch.Tensor) -> torch.Tensor:
        """exp(-theta_bar_t) = exp(-dt * sum theta_1..t), from a float64 table."""
        return self._at(self._decays, t, like)

    # -- forward marginals -----------------------------------------------------------------
    def marginal_mean(self, x0: torch.Tensor, mu: torch.Tensor, t) -> torch.Tensor:
        return mu + (x0 - mu) * self._decay(t, x0)

    def marginal_std(self, t) -> torch.Tensor:
        if isinstance(t, torch.Tensor) and t.ndim > 0:
            return self.sigma_bars.to(t.device)[t.long()]
        return self.sigma_bars[int(t)]

    def sample_xt(self, x0: torch.Tensor, mu: torch.Tensor, t, noise: torch.Tensor) -> torch.Tensor:
        return self.marginal_mean(x0, mu, t) + self._at(self.sigma_bars, t, x0) * noise

    def class_log_likelihood(self, xt: torch.Tensor, mu: torch.Tensor, colors: torch.Tensor, t) -> torch.Tensor:
        """log p(x_t | x0 = colour k) per pixel, up to a constant: (B, K, H, W) for (K, C) colours.

        The marginal is Gaussian around mu + (c_k - mu) e^{-theta_bar_t} with std sigma_bar_t in
        every channel; at small t this separates the classes perfectly, at t = T barely at all.
        """
        xt, mu = xt.float(), mu.float()
        decay = self._decay(t, xt).float()
        var = self._at(self.sigma_bars, t, xt).float() ** 2
        means = mu[:, None] + (colors.float()[None, :, :, None, None] - mu[:, None]) * decay[:, None]
        return -((xt[:, None] - means) ** 2).sum(2) / (2 * var)

    def noise_from_state(self, xt: torch.Tensor, x0: torch.Tensor, mu: torch.Tensor, t) -> torch.Tensor:
        """Inverse of sample_xt: the noise that turns x0 into xt."""
        return (xt - self.marginal_mean(x0, mu, t)) / self._at(self.sigma_bars, t, xt)

    def x0_from_noise(self, xt: torch.Tensor, noise: torch.Tensor, mu: torch.Tensor, t) -> torch.Tensor:
        """x0 implied by a noise estimate (used by the strided sampler)."""
        return mu + (xt - mu - self._at(self.sigma_bars, t, xt) * noise) / self._decay(t, xt)

    def optimal_reverse_state(self, xt, x0, mu, t) -> torch.Tensor:
        """x*_{t-1}: the mean of p(x_{t-1} | x_t, x0), IR-SDE's maximum-likelihood training target."""
        return self.bridge_mean(xt, x0, mu, t, t - 1)

    # -- arbitrary jumps t -> s < t (strided sampling) --------------------------------------
    def bridge_mean(self, xt, x0, mu, t, s) -> torch.Tensor:
        """Mean of p(x_s | x_t, x0) for s < t; with s = t-1 this is the optimal reverse state."""
        B = self._decay(t, xt)  # e^{-theta_bar_t}
        C = self._decay(s, xt)  # e^{-theta_bar_s}
        A = B / C  # e^{-(theta_bar_t - theta_bar_s)}, the decay from s to t
        denom = 1 - B**2
        return A * (1 - C**2) / denom * (xt - mu) + C * (1 - A**2) / denom * (x0 - mu) + mu

    def bridge_std(self, t, s, like: torch.Tensor) -> torch.Tensor:
        B = self._decay(t, like)
        C = self._decay(s, like)
        A = B / C
        return self.max_sigma * torch.sqrt((1 - C**2) * (1 - A**2) / (1 - B**2))

    def strided_step(self, x, noise_pred, t, s, mu, noise: torch.Tensor | None = None, clip=None) -> torch.Tensor:
        """Jump t -> s from a noise estimate.

        With `noise` it samples p(x_s | x_t, x0_hat) (ancestral, the stochastic sampler); with
        noise=None it is the deterministic DDIM-style jump that keeps the predicted noise direction
        (x_s = marginal mean at s + sigma_bar_s * noise_pred), the ODE-like sampler. `clip`
        (lo, hi) bounds x0_hat: dividing by e^{-theta_bar_t} (1/eps at t = T) amplifies noise errors.
        """
        x0_hat = self.x0_from_noise(x, noise_pred, mu, t)
        if clip is not None:
            x0_hat = x0_hat.clamp(*clip)
        if noise is None:
            return self.marginal_mean(x0_hat, mu, s) + self._at(self.sigma_bars, s, x) * noise_pred
        return self.bridge_mean(x, x0_hat, mu, t, s) + self.bridge_std(t, s, x) * noise
