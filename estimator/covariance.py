"""The asymptotic covariance of the empirical wavelet variance under a model.

For a Gaussian process with spectrum S_x, the Haar WV estimates at levels i, k have

    Cov(nu_hat_i, nu_hat_k) ~ 2 int_{-1/2}^{1/2} G_i(f) G_k(f) df / max(M_i, M_k),
    G_j(f) = |H_j(f)|^2 S_x(f),  |H_j(f)|^2 = 4 sin^4(pi f m_j) / (tau_j^2 sin^2(pi f)),

(divided by the efficiency for the robust estimator). With the model's spectrum in closed form
the integral has no sampling noise: the estimate from the periodogram (``wavelet_variance(...,
cov=True)``) has only a few ordinates under the kernels of the largest scales, and weights that
noisy, and correlated with nu_hat, push the GMWM objective well above its chi-square law.
The grid is the Fourier grid of the series plus its f = 0 ordinate (trapezoid rule), where
``G_j -> (tau_j^2 / 16) S_d(0)``: for red spectra it carries a large part of the largest scales'
integral.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from .core import scales
from .wavelet_variance import integrate_kernels


def model_wv_covariance(difference_spectrum, n: int, levels: int, eff: float = 1.0) -> Float[Array, "J J"]:
    """``Cov(nu_hat)`` (J x J) for N = ``n`` samples, from ``difference_spectrum(f)``, the spectral
    density of the model's first difference (see ``NoiseProcess.difference_spectrum``)."""
    n_grid = n
    s_d = difference_spectrum(jnp.arange(n_grid // 2 + 1) / n_grid)
    g0 = jnp.square(scales(levels)) / 16.0 * s_d[0]
    c_mat = integrate_kernels(s_d, n_grid, levels) + jnp.outer(g0, g0) / n_grid
    n_coef = n - scales(levels) + 1.0
    return 2.0 * c_mat / jnp.maximum(n_coef[:, None], n_coef[None, :]) / eff
